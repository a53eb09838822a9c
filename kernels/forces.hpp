// Accelerations from the pair forces of the SPH momentum equation (the pressure force of Eq. 4 and the
// viscous force of the pair model, kernels/viscosity.hpp) for the batch's members, with the integrator's
// final kick in the same launch when asked: the force pass over the pair list (kernels/pair_loop.hpp).
#pragma once

#include <stdexcept>
#include <type_traits>

#include <Kokkos_Core.hpp>

#include "batch.hpp"
#include "cell_list.hpp"
#include "pair_loop.hpp"
#include "pair_model.hpp"
#include "pair_scatter.hpp"
#include "sph_params.hpp"
#include "types.hpp"

namespace sph {

// a_i = (1/m) sum_j (f_ij^pot + f_ij^diss) with velocities `vel` (the predicted velocity in the integrator);
// with `kick`, also v_i += a_i dt/2 (v holds the half-step velocity then; no other particle reads it here).
// With a full list one launch gathers every pair twice. With a half list (list.half) a pair launch adds f_ij
// to i and f_ji = -f_ij to j through `scatter` (at least 3 K n entries), then a launch reads the sums (or one
// launch with a row block per work item, PairScatter::member_items): the pair coefficient is symmetric in
// (i, j) bit for bit, so Newton's third law holds exactly, also for a pair of two row blocks, which both
// rows compute. A list that kept its
// pair geometry (NeighborList::has_geometry, from filter_and_density at these positions) is read instead of
// recomputing the pair vectors.
template <class MemorySpace>
KOKKOS_INLINE_FUNCTION void finish_acceleration(const MemberData& md, const Fields<MemorySpace>& f, const int g,
                                                const double sum[3], const bool kick) {
  const double inv_m = 1.0 / md.params.mass, half = 0.5 * md.dt;
  for (int a = 0; a < 3; ++a) {
    const double ai = sum[a] * inv_m;
    f.a(g, a) = ai;
    if (kick) f.v(g, a) += ai * half;
  }
}

// The sum of the pair forces on a particle (scalar members, not an array: they stay in registers).
struct ForceSum {
  double x, y, z;
};

// The pair term of the force pass (kernels/pair_loop.hpp) of row g: f_ij (kernels/viscosity.hpp) into the
// row's sum and f_ji = -f_ij through a half list's scatter into j's. The pair coefficients are symmetric in
// (i, j) bit for bit, so Newton's third law holds exactly, also for a pair of two row blocks, which both rows
// compute. With ReadGeometry the pair vectors come from the list's kept geometry (the density pass of these
// positions computed them with the same expressions: the same bits).
template <class Model, class Box, class MemorySpace, class Geometry>
struct ForceTerm {
  static constexpr bool cached = std::is_same<Geometry, ReadGeometry>::value;
  using Pair = PairValues<3>;
  using Sum = ForceSum;
  using HostLoop = ChunkLoop;
  static constexpr bool scatters = true;
  static constexpr int kKept = 0;

  const Box& box;
  const PairConstants& pc;
  VectorRead<MemorySpace> x, vel;
  ScalarRead<MemorySpace> p_over_rho2, inv_rho;
  RowGeometryRead<MemorySpace> geometry;
  int g;
  double xi[3], vi[3];
  double pr_i, ir_i;

  KOKKOS_FORCEINLINE_FUNCTION Pair pair(const int q, const int j) const {
    double d[3], dv[3], r;
    if constexpr (cached) {
      for (int a = 0; a < 3; ++a) {
        d[a] = geometry(g, a, q);
        dv[a] = vi[a] - vel(j, a);
      }
      dv[2] += geometry(g, 4, q);
      r = geometry(g, 3, q);
    } else {
      for (int a = 0; a < 3; ++a) {
        d[a] = xi[a] - x(j, a);
        dv[a] = vi[a] - vel(j, a);
      }
      box.minimum_image(d, dv);
      r = math::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    }
    const PairTerms t = pair_terms<Model>(pc, d, r, dv, pr_i, p_over_rho2(j), ir_i, inv_rho(j));
    Pair p;
    Model::Viscosity::force(t, d, dv, p.v);
    return p;
  }
  KOKKOS_FORCEINLINE_FUNCTION void add(Sum& s, const int /*q*/, const Pair& p, const double /*share*/) const {
    s.x += p.v[0];
    s.y += p.v[1];
    s.z += p.v[2];
  }
  template <class Out>
  KOKKOS_FORCEINLINE_FUNCTION void scatter(const Out& out, const int j, const Pair& p) const {
    out.add(3 * j, -p.v[0]);
    out.add(3 * j + 1, -p.v[1]);
    out.add(3 * j + 2, -p.v[2]);
  }
};

// The force pass (kernels/pair_loop.hpp, run_pair_pass): each row's sum of f_ij, finished into a_i (and the
// kick) in the same launch (full list: every pair gathered twice in all) or from the scatter's sums (half
// list). With row blocks the rows read the member's velocities, P/rho^2, 1/rho and, without kept geometry,
// positions from a partner mirror.
template <class Model, class Box, class MemorySpace, class Geometry>
struct ForcePass {
  using Term = ForceTerm<Model, Box, MemorySpace, Geometry>;
  static constexpr bool cached = Term::cached;
  struct Reads {
    VectorView<MemorySpace> x, vel;
    ScalarView<MemorySpace> p_over_rho2, inv_rho;
  };
  Fields<MemorySpace> fields;
  NeighborList<MemorySpace> nl;
  Reads in;
  bool kick;

  KOKKOS_INLINE_FUNCTION const Reads& reads() const { return in; }
  KOKKOS_INLINE_FUNCTION std::size_t mirror_doubles(const std::size_t total) const { return (cached ? 5 : 8) * total; }
  KOKKOS_INLINE_FUNCTION Reads mirrored(const Reads& r, double* const mirror, const std::size_t first,
                                        const std::size_t last, const std::size_t total) const {
    double* const mv = mirror;
    double* const mp = mirror + 3 * total;
    double* const mr = mirror + 4 * total;
    for (std::size_t e = 3 * first; e < 3 * last; ++e) mv[e] = r.vel.data()[e];
    for (std::size_t e = first; e < last; ++e) {
      mp[e] = r.p_over_rho2.data()[e];
      mr[e] = r.inv_rho.data()[e];
    }
    Reads out{r.x, VectorView<MemorySpace>(mv, total), ScalarView<MemorySpace>(mp, total),
              ScalarView<MemorySpace>(mr, total)};
    if constexpr (!cached) {
      double* const mx = mirror + 5 * total;
      for (std::size_t e = 3 * first; e < 3 * last; ++e) mx[e] = r.x.data()[e];
      out.x = VectorView<MemorySpace>(mx, total);
    }
    return out;
  }
  template <class List, class Blocks, class Loop = RowLoopOf<Term, MemorySpace>, class Out>
  KOKKOS_FORCEINLINE_FUNCTION ForceSum row(const MemberData& md, const Box& box, const Reads& r, const int g,
                                           const RowRange& block, const Out& out) const {
    const PairConstants pc = pair_constants<Model>(md.params);
    const Term term{box,
                    pc,
                    VectorRead<MemorySpace>(r.x),
                    VectorRead<MemorySpace>(r.vel),
                    ScalarRead<MemorySpace>(r.p_over_rho2),
                    ScalarRead<MemorySpace>(r.inv_rho),
                    RowGeometryRead<MemorySpace>(nl.geometry, g),
                    g,
                    {r.x(g, 0), r.x(g, 1), r.x(g, 2)},
                    {r.vel(g, 0), r.vel(g, 1), r.vel(g, 2)},
                    r.p_over_rho2(g),
                    r.inv_rho(g)};
    ForceSum sum{0.0, 0.0, 0.0};
    for_each_pair<List, Blocks, Loop>(term, nl, g, block, out, sum);
    return sum;
  }
  template <class Out>
  KOKKOS_FORCEINLINE_FUNCTION void scatter_own(const Out& out, const int g, const ForceSum& s) const {
    out.add(3 * g, s.x);
    out.add(3 * g + 1, s.y);
    out.add(3 * g + 2, s.z);
  }
  KOKKOS_INLINE_FUNCTION void finish(const MemberData& md, const int g, const ForceSum& s) const {
    const double sum[3] = {s.x, s.y, s.z};
    finish_acceleration(md, fields, g, sum, kick);
  }
  template <class Scatter>
  KOKKOS_INLINE_FUNCTION void finish_half(const MemberData& md, const int g, const Scatter& sc, const bool first) const {
    if (first) {
      const double sum[3] = {sc.take_first(3 * g), sc.take_first(3 * g + 1), sc.take_first(3 * g + 2)};
      finish_acceleration(md, fields, g, sum, kick);
    } else {
      const double sum[3] = {sc.take(3 * g), sc.take(3 * g + 1), sc.take(3 * g + 2)};
      finish_acceleration(md, fields, g, sum, kick);
    }
  }
};

template <class Box, class Model = DefaultPairModel, class ExecutionSpace, class MemorySpace>
void compute_accelerations(const ExecutionSpace& exec, const Batch<MemorySpace>& batch, const Fields<MemorySpace>& f,
                           const VectorView<MemorySpace>& vel, const NeighborList<MemorySpace>& list, bool kick,
                           const PairScatter<ExecutionSpace>& scatter) {
  if (list.half && scatter.entries() < 3 * static_cast<int>(f.x.extent(0)))
    throw std::logic_error("compute_accelerations: the half list's scatter has fewer than 3 entries per particle");
  auto run = [&](auto geometry) {
    using Pass = ForcePass<Model, Box, MemorySpace, decltype(geometry)>;
    const Pass pass{f, list, {f.x, vel, f.p_over_rho2, f.inv_rho}, kick};
    run_pair_pass<Box>(exec, batch, pass, scatter, list.half, "sph::forces", "sph::forces_pairs",
                       "sph::forces_members");
  };
  if (list.has_geometry())
    run(ReadGeometry{});
  else
    run(ComputeGeometry{});
}

// One cell, no batch (tests, benchmarks): accelerations from `vel` (full or half list), no kick.
template <class ExecutionSpace, class MemorySpace, class Box>
void compute_accelerations(const ExecutionSpace& exec, const Box& box, const SPHParams& params,
                           const Fields<MemorySpace>& f, const VectorView<MemorySpace>& vel,
                           const NeighborList<MemorySpace>& list) {
  MemberData m = member_geometry(box, params.cutoff());
  m.params = params;
  const int total = static_cast<int>(f.x.extent(0));
  const PairScatter<ExecutionSpace> scatter =
      list.half ? PairScatter<ExecutionSpace>(exec, 3 * total, "sph::force_scatter") : PairScatter<ExecutionSpace>();
  compute_accelerations<Box>(exec, single_member_batch<MemorySpace>(m, total), f, vel, list, false, scatter);
}

}  // namespace sph
