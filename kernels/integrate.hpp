// Velocity Verlet for velocity-dependent forces (docs/physics.md). The step is three launches over the
// batch (five with half neighbour lists run by rows, where density and forces are each a pair launch and a
// per-particle one; three again with a row block per work item, kernels/pair_scatter.hpp; one on host
// backends with at most a block per thread, kernels/step_launch.hpp), and the filter of the pair list when
// it is due:
//   kick_drift:   v_half = v + a dt/2; r += v_half dt; Lees–Edwards remap of the particles that crossed an x
//                 face (their z shifts by -+delta and the half-step velocity, the only velocity-like field
//                 alive here, by -+shear_rate L in z), and periodic wrap of y, z;
//   displacement (kernels/cell_list.hpp, squared_displacement): the tests of the stored neighbour list and
//                 of the pair list, in kick_drift's launch and loop (kick_drift_and_displacement) when the
//                 lists have a skin;
//   density (kernels/density.hpp, after neighbor_filter when the pair list is due): rho, P and the
//                 predictor v~ = v_half + a dt/2;
//   forces:       a(r, v~), then v = v_half + a dt/2 (kernels/forces.hpp).
// Each member uses its own dt, offset delta (at the new time) and jump.
#pragma once

#include <Kokkos_Core.hpp>

#include "batch.hpp"
#include "cell_list.hpp"
#include "math.hpp"
#include "reducer.hpp"
#include "row_chunks.hpp"
#include "types.hpp"

namespace sph {

// Number of box lengths to subtract from a coordinate to bring it into [-L/2, L/2).
KOKKOS_INLINE_FUNCTION double wrap_count(double coordinate, double L) { return math::floor((coordinate + 0.5 * L) / L); }

// The kick and drift of particle g of a member.
template <class MemorySpace>
KOKKOS_INLINE_FUNCTION void kick_drift_particle(const MemberData& md, const Fields<MemorySpace>& f, const int g) {
  const double dt = md.dt, half = 0.5 * dt, L = md.L;
  double u[3], r[3];
  for (int c = 0; c < 3; ++c) {
    u[c] = f.v(g, c) + f.a(g, c) * half;
    r[c] = f.x(g, c) + u[c] * dt;
  }
  // +1: left through +x, -1: through -x. No branch: with w = 0 the three subtractions take away +0 and
  // change no bit, and the host's vectorised kick (kick_drift_block) runs the same expressions.
  const double w = wrap_count(r[0], L);
  r[0] -= w * L;
  r[2] -= w * md.offset;
  u[2] -= w * md.jump;
  r[1] -= L * wrap_count(r[1], L);
  r[2] -= L * wrap_count(r[2], L);
  for (int c = 0; c < 3; ++c) {
    f.x(g, c) = r[c];
    f.v(g, c) = u[c];
  }
}

template <class ExecutionSpace, class MemorySpace>
void kick_drift(const ExecutionSpace& exec, const Batch<MemorySpace>& batch, const Fields<MemorySpace>& f) {
  const Batch<MemorySpace> b = batch;
  const Fields<MemorySpace> fields = f;
  Kokkos::parallel_for(
      "sph::kick_drift", Kokkos::RangePolicy<ExecutionSpace>(exec, 0, b.work()), KOKKOS_LAMBDA(const int t) {
        kick_drift_particle(b.members(b.member(t)), fields, b.particle(t));
      });
}

// kick_drift_particle and the two squared displacements (squared_displacement) of the m particles from g0
// on, with the member's fields as host pointers (LayoutRight, component a of particle g at 3 g + a): a loop
// that the compiler can vectorise (restrict pointers, no branch), the same expressions as the
// per-particle form. They are written out here on purpose: with the kick in a shared function taking the
// components by pointer, gcc 12 no longer vectorised this loop (the kick phase of N = 1000 went from 7.1 to
// 14.7 us), and Neighbors.KickDriftBlocksEqualParticleForm holds the two forms to the same bits.
template <class Box>
KOKKOS_INLINE_FUNCTION void kick_drift_block(const MemberData& md, const Box& box, const int g0, const int m,
                                             double* __restrict__ x, double* __restrict__ v,
                                             const double* __restrict__ a, const double* __restrict__ x_ref,
                                             const double* __restrict__ x_filter, const double e, const double ef,
                                             double* __restrict__ r2_build, double* __restrict__ r2_filter) {
  const double dt = md.dt, half = 0.5 * dt, L = md.L;
  for (int u = 0; u < m; ++u) {
    const int g = g0 + u;
    double vel[3], r[3];
    for (int c = 0; c < 3; ++c) {
      vel[c] = v[3 * g + c] + a[3 * g + c] * half;
      r[c] = x[3 * g + c] + vel[c] * dt;
    }
    const double w = wrap_count(r[0], L);
    r[0] -= w * L;
    r[2] -= w * md.offset;
    vel[2] -= w * md.jump;
    r[1] -= L * wrap_count(r[1], L);
    r[2] -= L * wrap_count(r[2], L);
    for (int c = 0; c < 3; ++c) {
      x[3 * g + c] = r[c];
      v[3 * g + c] = vel[c];
    }
    double d[3] = {r[0] - x_ref[3 * g], r[1] - x_ref[3 * g + 1], r[2] - x_ref[3 * g + 2] - e * x_ref[3 * g]};
    box.minimum_image(d);
    r2_build[u] = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    double df[3] = {r[0] - x_filter[3 * g], r[1] - x_filter[3 * g + 1], r[2] - x_filter[3 * g + 2] - ef * x_filter[3 * g]};
    box.minimum_image(df);
    r2_filter[u] = df[0] * df[0] + df[1] * df[1] + df[2] * df[2];
  }
}

// kick_drift_block over particles [first, last) of a member in chunks of kRowChunk, with the largest squared
// displacements since the stored list's build and the pair list's filter (host; the same bits as the
// per-particle form, whatever the chunks).
template <class Box, class MemorySpace>
KOKKOS_INLINE_FUNCTION DisplacementMax kick_drift_range(const MemberData& md, const Box& box,
                                                        const Fields<MemorySpace>& f, const int first,
                                                        const int last) {
  DisplacementMax m;
  for (int i0 = first; i0 < last; i0 += kRowChunk) {
    const int len = last - i0 < kRowChunk ? last - i0 : kRowChunk;
    double r2[kRowChunk], r2_filter[kRowChunk];
    kick_drift_block(md, box, i0, len, vector_pointer(f.x), vector_pointer(f.v), vector_pointer(f.a),
                     vector_pointer(f.x_ref), vector_pointer(f.x_filter), md.strain_since_build,
                     md.strain_since_filter, r2, r2_filter);
    for (int u = 0; u < len; ++u) {
      if (r2[u] > m.build) m.build = r2[u];
      if (r2_filter[u] > m.filter) m.filter = r2_filter[u];
    }
  }
  return m;
}

// The particles of member k in kick_drift_and_displacement: each moved, with the largest displacements D^2
// and D_f^2 since the stored list's build and the pair list's filter. (A function of its own, not a branch of
// the launch's lambda: nvcc does not let an extended lambda capture a variable first inside an if constexpr.)
template <class Box, class Member, class MemorySpace>
KOKKOS_INLINE_FUNCTION DisplacementMax member_kick_drift(const Member& team, const MemberData& md, const Box& box,
                                                         const Fields<MemorySpace>& fields, const int k, const int n) {
  const double e = md.strain_since_build, ef = md.strain_since_filter;
  DisplacementMax largest;
  if constexpr (kTwoPassRows<MemorySpace>) {
    // Host: blocks of kRowChunk particles through the vectorised loop, then their largest (a maximum is exact
    // in any order, so the same bits).
    const int blocks = (n + kRowChunk - 1) / kRowChunk;
    Kokkos::parallel_reduce(
        Kokkos::TeamThreadRange(team, blocks),
        [&](const int block, DisplacementMax& m) {
          const int i0 = k * n + block * kRowChunk, i1 = i0 + kRowChunk < (k + 1) * n ? i0 + kRowChunk : (k + 1) * n;
          m.join(kick_drift_range(md, box, fields, i0, i1));
        },
        JoinReducer<DisplacementMax, MemorySpace>(largest));
  } else {
    Kokkos::parallel_reduce(
        Kokkos::TeamThreadRange(team, n),
        [&](const int i, DisplacementMax& m) {
          const int g = k * n + i;
          kick_drift_particle(md, fields, g);
          const double r2 = squared_displacement(box, fields.x, fields.x_ref, e, g);
          const double r2_filter = squared_displacement(box, fields.x, fields.x_filter, ef, g);
          if (r2 > m.build) m.build = r2;
          if (r2_filter > m.filter) m.filter = r2_filter;
        },
        JoinReducer<DisplacementMax, MemorySpace>(largest));
  }
  return largest;
}

// kick_drift and the rebuild test of each member in one launch: a team per member moves each of its
// particles and takes its displacements since the stored list's build and the pair list's filter
// (squared_displacement, kernels/cell_list.hpp) from the new position, in the same loop (a particle's
// displacement depends on nothing but its own position), then writes the member's largest, D and D_f, to
// out(k) and out_filter(k). The same arithmetic as a kick_drift launch followed by the reductions, so the
// same bits; one pass over the particles.
template <class Box, class ExecutionSpace, class MemorySpace>
void kick_drift_and_displacement(const ExecutionSpace& exec, const Batch<MemorySpace>& batch,
                                 const Fields<MemorySpace>& f, const ScalarView<MemorySpace>& out,
                                 const ScalarView<MemorySpace>& out_filter) {
  const Batch<MemorySpace> b = batch;
  const Fields<MemorySpace> fields = f;
  const int n = b.n;
  using Member = typename Kokkos::TeamPolicy<ExecutionSpace>::member_type;
  Kokkos::parallel_for(
      "sph::kick_drift_displacement", member_team_policy(exec, b.n_tasks), KOKKOS_LAMBDA(const Member& team) {
        const int k = b.tasks(team.league_rank());
        const MemberData md = b.members(k);
        const Box box = BoxOf<Box>::make(md);
        const DisplacementMax largest = member_kick_drift(team, md, box, fields, k, n);
        Kokkos::single(Kokkos::PerTeam(team), [&]() {
          out(k) = math::sqrt(largest.build);
          out_filter(k) = math::sqrt(largest.filter);
        });
      });
}

// The kick launch of the device-resident step (Ensemble::advance): a team per member whose record says it steps
// (phase not overflowed, step below its target) advances the record one step (advance_member), moves the
// particles (member_kick_drift, the same arithmetic as kick_drift_and_displacement), decides from D and D_f
// as the host does (Ensemble::lists_due) whether the stored list is rebuilt and the pair list filtered in this
// step, and writes the record back with the step's counters and flags. For a rebuild it also clears the
// member's cell counts (cells_fill, ncells per member) for the build launches that follow. A member that does
// not step gets phase kPhaseIdle, so the step's other launches skip it. Each team reads and writes only its
// own member's record, after its team reduction: no other team reads it in this launch.
template <class Box, class ExecutionSpace, class MemorySpace, class FillView>
void kick_drift_resident(const ExecutionSpace& exec, const Batch<MemorySpace>& batch,
                         const Kokkos::View<MemberData*, MemorySpace>& table, const Fields<MemorySpace>& f,
                         const FillView& cells_fill, const int ncells, const ScalarView<MemorySpace>& out,
                         const ScalarView<MemorySpace>& out_filter) {
  const Batch<MemorySpace> b = batch;
  const Kokkos::View<MemberData*, MemorySpace> members = table;
  const Fields<MemorySpace> fields = f;
  const FillView fill = cells_fill;
  const int n = b.n, nc = ncells;
  using Member = typename Kokkos::TeamPolicy<ExecutionSpace>::member_type;
  Kokkos::parallel_for(
      "sph::kick_drift_resident", member_team_policy(exec, b.n_tasks), KOKKOS_LAMBDA(const Member& team) {
        const int k = b.tasks(team.league_rank());
        MemberData md = members(k);
        team.team_barrier();  // every thread holds the record before it may change
        if (md.phase == kPhaseOverflow || md.step >= md.target) {
          Kokkos::single(Kokkos::PerTeam(team), [&]() {
            if (md.phase == kPhaseInStep) members(k).phase = kPhaseIdle;
            members(k).rebuild = 0;
            members(k).refilter = 0;
          });
          return;
        }
        advance_member(md);
        const Box box = BoxOf<Box>::make(md);
        const DisplacementMax largest = member_kick_drift(team, md, box, fields, k, n);
        // The reduction's result is every thread's: each takes the same decision.
        const double D = math::sqrt(largest.build), D_filter = math::sqrt(largest.filter);
        const bool rebuild = needs_rebuild(md.pair_range, md.list_cutoff, md.strain_since_build, D);
        const bool refilter = rebuild || needs_rebuild(md.params.cutoff(), md.pair_range, md.strain_since_filter, D_filter);
        if (rebuild) Kokkos::parallel_for(Kokkos::TeamThreadRange(team, nc), [&](const int c) { fill(k * nc + c) = 0; });
        Kokkos::single(Kokkos::PerTeam(team), [&]() {
          MemberData m = md;
          if (rebuild) {
            m.build_step = m.step;
            m.builds += 1;
          }
          if (refilter) {
            m.filter_step = m.step;
            m.filters += 1;
          }
          m.rebuild = rebuild ? 1 : 0;
          m.refilter = refilter ? 1 : 0;
          m.phase = kPhaseInStep;
          members(k) = m;
          out(k) = D;
          out_filter(k) = D_filter;
        });
      });
}

}  // namespace sph
