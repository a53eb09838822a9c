// Density by summation with the self term, rho_i = m sum_j W_ij, the Tait pressure P_i = P(rho_i), and the
// per-particle factors of the pair loops (P_i / rho_i^2 and 1 / rho_i), for the batch's members. The same
// launch can form the integrator's predicted velocity v~ = v + a dt/2 (it needs nothing from the neighbours).
#pragma once

#include <stdexcept>

#include <Kokkos_Core.hpp>

#include "batch.hpp"
#include "cell_list.hpp"
#include "cubic_spline.hpp"
#include "pair_scatter.hpp"
#include "types.hpp"

namespace sph {

// Density, pressure and the per-particle factors of particle g from its summed kernel values (self term
// included) and, with predict, the predictor.
template <class MemorySpace>
KOKKOS_INLINE_FUNCTION void finish_density(const MemberData& md, const Fields<MemorySpace>& f, const int g,
                                           const double kernel_sum, const bool predict) {
  const double r = md.params.mass * kernel_sum;
  const double P = md.params.eos.pressure(r);
  f.rho(g) = r;
  f.p(g) = P;
  f.p_over_rho2(g) = P / (r * r);
  f.inv_rho(g) = 1.0 / r;
  if (predict) {
    const double half = 0.5 * md.dt;
    for (int c = 0; c < 3; ++c) f.v_pred(g, c) = f.v(g, c) + f.a(g, c) * half;
  }
}

// W_ij of particles g and j (nearest image), from ih = 1/h.
template <class Box, class MemorySpace>
KOKKOS_INLINE_FUNCTION double pair_kernel(const Box& box, const double ih, const VectorView<MemorySpace>& x,
                                          const int g, const int j) {
  double d[3] = {x(g, 0) - x(j, 0), x(g, 1) - x(j, 1), x(g, 2) - x(j, 2)};
  box.minimum_image(d);
  return CubicSpline::W_inv(math::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]), ih);
}

namespace detail {
// The pair launch of a half list: sum_j W_ij into i's own sum and W_ij into j's, through the scatter.
template <bool Atomic, class Box, class ExecutionSpace, class MemorySpace>
void density_pairs(const ExecutionSpace& exec, const Batch<MemorySpace>& b, const VectorView<MemorySpace>& x,
                   const NeighborList<MemorySpace>& nl, const PairScatter<ExecutionSpace>& sc) {
  Kokkos::parallel_for(
      "sph::density_pairs", Kokkos::RangePolicy<ExecutionSpace>(exec, 0, b.work()), KOKKOS_LAMBDA(const int t) {
        const int k = b.member(t), g = b.particle(t);
        const MemberData md = b.members(k);
        const Box box = BoxOf<Box>::make(md);
        const double ih = 1.0 / md.params.h;
        const int id = sc.acquire();
        const ScatterRow<Atomic> out = sc.template row<Atomic>(id);
        double sum = 0.0;
        const int count = nl.count(g);
        for (int q = 0; q < count; ++q) {
          const int j = nl.neighbor(g, q);
          const double w = pair_kernel(box, ih, x, g, j);
          sum += w;
          out.add(j, w);
        }
        out.add(g, sum);
        sc.release(id);
      });
}
}  // namespace detail

// With a full list: one launch, each particle sums over all its neighbours. With a half list (list.half):
// a pair launch that adds W_ij to both particles through `scatter` (at least K n entries), then a launch
// that reads the sums.
template <class Box, class ExecutionSpace, class MemorySpace>
void compute_density(const ExecutionSpace& exec, const Batch<MemorySpace>& batch, const Fields<MemorySpace>& f,
                     const NeighborList<MemorySpace>& list, bool predict, const PairScatter<ExecutionSpace>& scatter) {
  const Batch<MemorySpace> b = batch;
  const NeighborList<MemorySpace> nl = list;
  const Fields<MemorySpace> fields = f;
  const auto x = f.x;
  if (!nl.half) {
    Kokkos::parallel_for(
        "sph::density", Kokkos::RangePolicy<ExecutionSpace>(exec, 0, b.work()), KOKKOS_LAMBDA(const int t) {
          const int k = b.member(t), g = b.particle(t);
          const MemberData md = b.members(k);
          const Box box = BoxOf<Box>::make(md);
          const double ih = 1.0 / md.params.h;
          double sum = CubicSpline::W_inv(0.0, ih);
          const int count = nl.count(g);
          for (int q = 0; q < count; ++q) sum += pair_kernel(box, ih, x, g, nl.neighbor(g, q));
          finish_density(md, fields, g, sum, predict);
        });
    return;
  }
  if (scatter.entries() < static_cast<int>(x.extent(0)))
    throw std::logic_error("compute_density: the half list's scatter has fewer entries than particles");
  if (scatter.atomic)
    detail::density_pairs<true, Box>(exec, b, x, nl, scatter);
  else
    detail::density_pairs<false, Box>(exec, b, x, nl, scatter);
  const PairScatter<ExecutionSpace> sc = scatter;
  Kokkos::parallel_for(
      "sph::density", Kokkos::RangePolicy<ExecutionSpace>(exec, 0, b.work()), KOKKOS_LAMBDA(const int t) {
        const int k = b.member(t), g = b.particle(t);
        const MemberData md = b.members(k);
        finish_density(md, fields, g, CubicSpline::W(0.0, md.params.h) + sc.take(g), predict);
      });
}

// One cell, no batch (tests, benchmarks): density and pressure from `list` (full or half).
template <class ExecutionSpace, class MemorySpace, class Box>
void compute_density(const ExecutionSpace& exec, const Box& box, const SPHParams& params, const Fields<MemorySpace>& f,
                     const NeighborList<MemorySpace>& list) {
  MemberData m = member_geometry(box, params.cutoff());
  m.params = params;
  const int total = static_cast<int>(f.x.extent(0));
  const PairScatter<ExecutionSpace> scatter =
      list.half ? PairScatter<ExecutionSpace>(exec, total, "sph::density_scatter") : PairScatter<ExecutionSpace>();
  compute_density<Box>(exec, single_member_batch<MemorySpace>(m, total), f, list, false, scatter);
}

}  // namespace sph
