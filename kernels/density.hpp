// Density by summation with the self term, rho_i = m sum_j W_ij, the Tait pressure P_i = P(rho_i), and the
// per-particle factors of the pair loops (P_i / rho_i^2 and 1 / rho_i), for the batch's members. The same
// launch can form the integrator's predicted velocity v~ = v + a dt/2 (it needs nothing from the neighbours).
#pragma once

#include <Kokkos_Core.hpp>

#include "batch.hpp"
#include "cell_list.hpp"
#include "cubic_spline.hpp"
#include "types.hpp"

namespace sph {

template <class Box, class ExecutionSpace, class MemorySpace>
void compute_density(const ExecutionSpace& exec, const Batch<MemorySpace>& batch, const Fields<MemorySpace>& f,
                     const NeighborList<MemorySpace>& list, bool predict) {
  const Batch<MemorySpace> b = batch;
  const NeighborList<MemorySpace> nl = list;
  const auto x = f.x, v = f.v, v_pred = f.v_pred, a = f.a;
  const auto rho = f.rho, pressure = f.p, p_over_rho2 = f.p_over_rho2, inv_rho = f.inv_rho;
  Kokkos::parallel_for(
      "sph::density", Kokkos::RangePolicy<ExecutionSpace>(exec, 0, b.work()), KOKKOS_LAMBDA(const int t) {
        const int k = b.member(t), g = b.particle(t);
        const MemberData md = b.members(k);
        const Box box = BoxOf<Box>::make(md);
        const double h = md.params.h;
        double sum = CubicSpline::W(0.0, h);
        const int count = nl.count(g);
        for (int q = 0; q < count; ++q) {
          const int j = nl.neighbor(g, q);
          double d[3] = {x(g, 0) - x(j, 0), x(g, 1) - x(j, 1), x(g, 2) - x(j, 2)};
          box.minimum_image(d);
          sum += CubicSpline::W(math::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]), h);
        }
        const double r = md.params.mass * sum;
        const double P = md.params.eos.pressure(r);
        rho(g) = r;
        pressure(g) = P;
        p_over_rho2(g) = P / (r * r);
        inv_rho(g) = 1.0 / r;
        if (predict) {
          const double half = 0.5 * md.dt;
          for (int c = 0; c < 3; ++c) v_pred(g, c) = v(g, c) + a(g, c) * half;
        }
      });
}

// One cell, no batch (tests, benchmarks): density and pressure from `list`.
template <class ExecutionSpace, class MemorySpace, class Box>
void compute_density(const ExecutionSpace& exec, const Box& box, const SPHParams& params, const Fields<MemorySpace>& f,
                     const NeighborList<MemorySpace>& list) {
  MemberData m = member_geometry(box, params.cutoff());
  m.params = params;
  compute_density<Box>(exec, single_member_batch<MemorySpace>(m, static_cast<int>(f.x.extent(0))), f, list, false);
}

}  // namespace sph
