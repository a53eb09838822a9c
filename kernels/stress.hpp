// Irving–Kirkwood stress of the whole cell (Eq. 7) as pressure tensors, and the other whole-cell sums of a
// sampled state, in one reduction per member:
//   sigma^kin  = (1/V) m sum_i c_i (x) c_i,     c_i = v_i - shear_rate x_i e_z (peculiar velocity),
//   sigma^pot  = (1/V) sum_{i<j} r_ij (x) f_ij^pot  = (1/2V) sum_i sum_{j != i} r_ij (x) f_ij^pot,
//   sigma^diss = (1/V) sum_{i<j} r_ij (x) f_ij^diss (likewise).
// A full neighbour list visits every pair twice; r_ij (x) f_ij is symmetric in (i, j), so each visit adds
// half. A half list (list.half) visits each pair once, which adds it whole.
#pragma once

#include <Kokkos_Core.hpp>

#include "batch.hpp"
#include "cell_list.hpp"
#include "forces.hpp"
#include "pair_loop.hpp"
#include "pair_model.hpp"
#include "reducer.hpp"
#include "row_chunks.hpp"
#include "types.hpp"

namespace sph {

struct StateSums {
  Tensor3 kinetic, potential, dissipative;  // sums before the 1/V
  double density = 0.0;                     // sum_i rho_i
  double pressure = 0.0;                    // sum_i P_i
  double kinetic_energy_peculiar = 0.0;     // sum_i m |c_i|^2 / 2
  double internal_energy = 0.0;             // sum_i m e(rho_i)
  double dissipation = 0.0;                 // -sum_{i<j} v_ij . f_ij^diss >= 0 (power lost to viscosity)
  double momentum_peculiar[3] = {0.0, 0.0, 0.0};  // sum_i m c_i

  KOKKOS_INLINE_FUNCTION StateSums() {}
  KOKKOS_INLINE_FUNCTION void join(const StateSums& o) {
    kinetic += o.kinetic;
    potential += o.potential;
    dissipative += o.dissipative;
    density += o.density;
    pressure += o.pressure;
    kinetic_energy_peculiar += o.kinetic_energy_peculiar;
    internal_energy += o.internal_energy;
    dissipation += o.dissipation;
    for (int a = 0; a < 3; ++a) momentum_peculiar[a] += o.momentum_peculiar[a];
  }
};

// The pair term of the stress sums (kernels/pair_loop.hpp) of row g: r_ij (x) f_ij^pot, r_ij (x) f_ij^diss
// and the power -v_ij . f_ij^diss, each with the row's share of the pair (1 when the row holds it alone, 1/2
// when the partner's row holds it too: a full list, or a pair of two row blocks). Nothing is scattered: the
// sums are the cell's. On hosts the rows run in lanes (LaneLoop).
struct StressPair {
  double d[3], f_pot[3], f_diss[3];
  double diss, power;  // the viscous coefficient and v_ij . e (e: the direction of f^diss)
};
template <class Model, class Box, class MemorySpace>
struct StressTerm {
  using Pair = StressPair;
  using Sum = StateSums;
  using HostLoop = LaneLoop;
  static constexpr bool scatters = false;
  static constexpr int kKept = 0;
  static constexpr int kLaneSums = 19;  // sigma^pot, sigma^diss, dissipation

  const Box& box;
  const PairConstants& pc;
  VectorRead<MemorySpace> x, v;
  ScalarRead<MemorySpace> p_over_rho2, inv_rho;
  double xi[3], vi[3];
  double pr_i, ir_i;

  KOKKOS_FORCEINLINE_FUNCTION Pair pair(const int /*q*/, const int j) const {
    Pair p;
    double dv[3] = {vi[0] - v(j, 0), vi[1] - v(j, 1), vi[2] - v(j, 2)};
    for (int a = 0; a < 3; ++a) p.d[a] = xi[a] - x(j, a);
    box.minimum_image(p.d, dv);
    const PairTerms t = pair_terms<Model>(pc, p.d, dv, pr_i, p_over_rho2(j), ir_i, inv_rho(j));
    const double* const e = Model::Viscosity::along(p.d, dv);
    for (int a = 0; a < 3; ++a) {
      p.f_pot[a] = t.pot * p.d[a];
      p.f_diss[a] = t.diss * e[a];
    }
    p.diss = t.diss;
    p.power = dv[0] * e[0] + dv[1] * e[1] + dv[2] * e[2];
    return p;
  }
  KOKKOS_FORCEINLINE_FUNCTION void add(Sum& s, const int /*q*/, const Pair& p, const double share) const {
    s.potential.add_outer(p.d, p.f_pot, share);
    s.dissipative.add_outer(p.d, p.f_diss, share);
    s.dissipation -= share * p.diss * p.power;
  }
  template <int L>
  KOKKOS_FORCEINLINE_FUNCTION void add_lane(double (&acc)[kLaneSums][L], const int l, const Pair& p,
                                            const double share) const {
    for (int a = 0; a < 3; ++a)
      for (int c = 0; c < 3; ++c) {
        acc[3 * a + c][l] += share * p.d[a] * p.f_pot[c];
        acc[9 + 3 * a + c][l] += share * p.d[a] * p.f_diss[c];
      }
    acc[18][l] -= share * p.diss * p.power;
  }
  template <int L>
  KOKKOS_FORCEINLINE_FUNCTION void add_lanes(Sum& s, const double (&acc)[kLaneSums][L]) const {
    for (int c = 0; c < 9; ++c) {
      s.potential.t[c] += acc[c][0];
      s.dissipative.t[c] += acc[9 + c][0];
    }
    s.dissipation += acc[18][0];
  }
};

// The sums of particle g (global index) of member k (of n particles, constants md) into s: its own terms and
// its row's pairs (StressTerm).
template <class Model, class Box, class MemorySpace>
KOKKOS_INLINE_FUNCTION void add_particle_sums(const MemberData& md, const Box& box, const Fields<MemorySpace>& f,
                                              const NeighborList<MemorySpace>& nl, const int k, const int n,
                                              const int g, StateSums& s) {
  const SPHParams& p = md.params;
  const double c[3] = {f.v(g, 0), f.v(g, 1), f.v(g, 2) - md.shear_rate * f.x(g, 0)};
  s.kinetic.add_outer(c, c, p.mass);
  s.kinetic_energy_peculiar += 0.5 * p.mass * (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]);
  for (int a = 0; a < 3; ++a) s.momentum_peculiar[a] += p.mass * c[a];
  const double rho_i = f.rho(g);
  s.density += rho_i;
  s.pressure += f.p(g);
  s.internal_energy += p.mass * p.eos.energy_per_mass(rho_i);
  const RowRange block = block_range_of(g, k, n, nl.half ? md.blocks : 1);
  const PairConstants pc = pair_constants<Model>(p);
  using Term = StressTerm<Model, Box, MemorySpace>;
  const Term term{box,
                  pc,
                  VectorRead<MemorySpace>(f.x),
                  VectorRead<MemorySpace>(f.v),
                  ScalarRead<MemorySpace>(f.p_over_rho2),
                  ScalarRead<MemorySpace>(f.inv_rho),
                  {f.x(g, 0), f.x(g, 1), f.x(g, 2)},
                  {f.v(g, 0), f.v(g, 1), f.v(g, 2)},
                  f.p_over_rho2(g),
                  f.inv_rho(g)};
  const NoScatter none{};
  if (nl.half)
    for_each_pair<HalfList, BlockTest, RowLoopOf<Term, MemorySpace>>(term, nl, g, block, none, s);
  else
    for_each_pair<FullList, BlockTest, RowLoopOf<Term, MemorySpace>>(term, nl, g, block, none, s);
}

// The launch bounds of a sample's kernels (reduce_states) on ExecutionSpace. A sample's thread holds the 38 sums
// of StateSums and a pair's terms at once. Kokkos launches a HIP kernel without bounds of its own with a
// bound of 1024 threads a block (Kokkos 3.4, and 4.x unless built with
// Kokkos_ENABLE_HIP_MULTIPLE_KERNEL_INSTANTIATIONS), which leaves it 64 VGPRs on CDNA GPUs: there these
// kernels spilled up to 571 VGPRs to 584 bytes of scratch per lane (gfx908, hipcc 5.2). A bound of 512
// threads gives them 128 VGPRs at 2 waves per SIMD instead of 4, with 2-41 VGPRs spilled (docs/performance.md,
// "GPU compile check"). CUDA keeps Kokkos' default, no bound: nvcc fits them in 174 registers without a spill,
// where a bound of 512 threads would cap them at 128. Host backends ignore launch bounds.
template <class ExecutionSpace>
struct StressLaunchBounds {
  using type = Kokkos::LaunchBounds<>;
};
#ifdef KOKKOS_ENABLE_HIP
template <>
struct StressLaunchBounds<HipExecutionSpace> {
  using type = Kokkos::LaunchBounds<512, 1>;
};
#endif

// Sums of each task member's state (x, v, rho, P of the same time) into out(k); the pair forces are
// recomputed from this v, so the dissipative stress belongs to the synchronised state, not to the
// integrator's predicted velocity. A lone member is one flat reduction over its particles; several members
// get one team each.
template <class Box, class Model = DefaultPairModel, class ExecutionSpace, class MemorySpace>
void reduce_states(const ExecutionSpace& exec, const Batch<MemorySpace>& batch, const Fields<MemorySpace>& f,
                   const NeighborList<MemorySpace>& list, const Kokkos::View<StateSums*, MemorySpace>& out) {
  const Batch<MemorySpace> b = batch;
  const NeighborList<MemorySpace> nl = list;
  const Fields<MemorySpace> fields = f;
  const int n = b.n;
  using Bounds = typename StressLaunchBounds<ExecutionSpace>::type;
  if (b.n_tasks == 1) {
    const int k = Kokkos::create_mirror_view_and_copy(Kokkos::HostSpace(), b.tasks)(0);
    StateSums total;
    Kokkos::parallel_reduce(
        "sph::stress", Kokkos::RangePolicy<ExecutionSpace, Bounds>(exec, 0, n),
        KOKKOS_LAMBDA(const int i, StateSums& s) {
          const MemberData md = b.members(k);
          add_particle_sums<Model>(md, BoxOf<Box>::make(md), fields, nl, k, n, k * n + i, s);
        },
        JoinReducer<StateSums, Kokkos::HostSpace>(total));
    exec.fence();
    // A copy from a View of the host value, not a fill with it: Kokkos 3.4's fill of a rank-0 View in a
    // logical memory space (the tests' emulated device) does not compile.
    const Kokkos::View<StateSums, Kokkos::HostSpace, Kokkos::MemoryUnmanaged> host_total(&total);
    Kokkos::deep_copy(Kokkos::subview(out, k), host_total);
    return;
  }
  using Member = typename Kokkos::TeamPolicy<ExecutionSpace, Bounds>::member_type;
  Kokkos::parallel_for(
      "sph::stress", member_team_policy<Bounds>(exec, b.n_tasks), KOKKOS_LAMBDA(const Member& team) {
        const int k = b.tasks(team.league_rank());
        const MemberData md = b.members(k);
        const Box box = BoxOf<Box>::make(md);
        StateSums total;
        Kokkos::parallel_reduce(
            Kokkos::TeamThreadRange(team, n),
            [&](const int i, StateSums& s) { add_particle_sums<Model>(md, box, fields, nl, k, n, k * n + i, s); },
            JoinReducer<StateSums, MemorySpace>(total));
        Kokkos::single(Kokkos::PerTeam(team), [&]() { out(k) = total; });
      });
}

// One cell, no batch (tests, benchmarks).
template <class ExecutionSpace, class MemorySpace, class Box>
StateSums reduce_state(const ExecutionSpace& exec, const Box& box, const SPHParams& params, double shear_rate,
                       const Fields<MemorySpace>& f, const NeighborList<MemorySpace>& list) {
  MemberData m = member_geometry(box, params.cutoff());
  m.params = params;
  m.shear_rate = shear_rate;
  Kokkos::View<StateSums*, MemorySpace> out("sph::state_sums", 1);
  reduce_states<Box>(exec, single_member_batch<MemorySpace>(m, static_cast<int>(f.x.extent(0))), f, list, out);
  auto host = Kokkos::create_mirror_view_and_copy(Kokkos::HostSpace(), out);
  return host(0);
}

}  // namespace sph
