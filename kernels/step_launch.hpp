// A whole velocity Verlet step of a batch in one launch, for host backends whose half-list passes run one row
// block of a member per work item (PairScatter::member_items) with no more such items than threads: one
// team of all the threads, thread r holding item r for the whole step, with barriers of the team between
// the phases instead of the fork and join of a launch per phase (docs/performance.md, "What bounds the
// 2-core step"):
//   1. kick_drift of the item's particles and their largest displacements (kick_drift_range);
//   barrier;
//   2. the rebuild and filter tests of every member (needs_rebuild, the same tests as
//      Ensemble::update_lists), each thread the same answers: if a stored list is due, the launch stops
//      here and the host rebuilds it and runs the rest of the step as separate launches;
//   3. the pair lists of the members that are due, each item its own rows (filter_row), then a barrier: if
//      a row overflowed the capacity, the launch stops and the host filters again with room;
//   4. the density pass of the item's block with the predictor (pair_block, kernels/pair_loop.hpp);
//   barrier;
//   5. the force pass of the item's block with the final kick (pair_block).
// Every phase runs the same per-particle and per-row code as the separate launches, and each block's rows in
// the same order, so the results are the same bits (tests compare the two). What the host needs afterwards
// comes back through small Views: the displacements of step 2 (for the rebuild or filter decisions), the
// largest filtered count, and whether the launch finished the step.
#pragma once

#include <type_traits>

#include <Kokkos_Core.hpp>

#include "batch.hpp"
#include "cell_list.hpp"
#include "density.hpp"
#include "forces.hpp"
#include "pair_loop.hpp"
#include "pair_model.hpp"
#include "integrate.hpp"
#include "math.hpp"
#include "pair_scatter.hpp"
#include "types.hpp"

namespace sph {

// What the launch leaves for the host: per thread (rows of at least the team size) the largest squared
// displacements of its item since the build and the filter, and its largest filtered count; and the
// outcome, StepLaunchStatus.
template <class MemorySpace>
struct StepLaunchScratch {
  Kokkos::View<double* [3], MemorySpace> items;
  Kokkos::View<int*, MemorySpace> status;  // one entry
};
enum StepLaunchStatus : int {
  kStepDone = 0,       // the whole step ran
  kStepListsDue = 1    // stopped after kick_drift: a stored list must be rebuilt, or a pair list filtered with room
};

namespace detail {
template <bool Keep, class Box, class Model, class ExecutionSpace>
void step_launch(const ExecutionSpace& exec, const Batch<Kokkos::HostSpace>& b, const Fields<Kokkos::HostSpace>& f,
                 const NeighborList<Kokkos::HostSpace>& stored, const NeighborList<Kokkos::HostSpace>& pairs,
                 const PairScatter<ExecutionSpace>& density_scatter, const PairScatter<ExecutionSpace>& force_scatter,
                 const ScalarView<Kokkos::HostSpace>& displacement,
                 const ScalarView<Kokkos::HostSpace>& displacement_filter,
                 const StepLaunchScratch<Kokkos::HostSpace>& scratch) {
  using Policy = Kokkos::TeamPolicy<ExecutionSpace>;
  const Fields<Kokkos::HostSpace> fields = f;
  const auto items = scratch.items;
  const auto status = scratch.status;
  const auto counts = pairs.counts;
  const auto neighbors = pairs.neighbors;
  const int capacity = pairs.capacity;
  const int threads = exec.concurrency();
  using DensityGeometry = std::conditional_t<Keep, KeepGeometry, ComputeGeometry>;
  using ForceGeometry = std::conditional_t<Keep, ReadGeometry, ComputeGeometry>;
  const DensityPass<typename Model::Kernel, Box, Kokkos::HostSpace, DensityGeometry> density{f, pairs, {f.x}, true};
  const ForcePass<Model, Box, Kokkos::HostSpace, ForceGeometry> forces{
      f, pairs, {f.x, f.v_pred, f.p_over_rho2, f.inv_rho}, true};
  Kokkos::parallel_for(
      "sph::step", Policy(exec, 1, threads), KOKKOS_LAMBDA(const typename Policy::member_type& team) {
        const int r = team.team_rank(), size = team.team_size();
        // Item r: block s of member k, counting the task members' blocks in order (none if r is past them).
        int k = -1, s = 0;
        for (int t = 0, left = r; t < b.n_tasks; ++t) {
          const int kt = b.tasks(t), blocks = b.members(kt).blocks;
          if (left < blocks) {
            k = kt;
            s = left;
            break;
          }
          left -= blocks;
        }
        // 1. The kick and drift of the item's particles.
        if (k >= 0) {
          const MemberData md = b.members(k);
          const RowRange block = block_range(k, b.n, md.blocks, s);
          const DisplacementMax m = kick_drift_range(md, BoxOf<Box>::make(md), fields, block.first, block.last);
          items(r, 0) = m.build;
          items(r, 1) = m.filter;
        }
        team.team_barrier();
        // 2. The list tests of every member from its items' largest displacements (a maximum is exact in any
        // order, so D and D_f are those of kick_drift_and_displacement).
        bool rebuild = false, any_due = false, own_due = false;
        for (int t = 0, item = 0; t < b.n_tasks; ++t) {
          const int kt = b.tasks(t);
          const MemberData md = b.members(kt);
          double d2 = 0.0, d2_filter = 0.0;
          for (int u = item; u < item + md.blocks; ++u) {
            if (items(u, 0) > d2) d2 = items(u, 0);
            if (items(u, 1) > d2_filter) d2_filter = items(u, 1);
          }
          item += md.blocks;
          const double D = math::sqrt(d2), D_filter = math::sqrt(d2_filter);
          if (r == 0) {
            displacement(kt) = D;
            displacement_filter(kt) = D_filter;
          }
          rebuild = rebuild || needs_rebuild(md.pair_range, md.list_cutoff, md.strain_since_build, D);
          const bool due = needs_rebuild(md.params.cutoff(), md.pair_range, md.strain_since_filter, D_filter);
          any_due = any_due || due;
          if (kt == k) own_due = due;
        }
        if (rebuild) {
          if (r == 0) status(0) = kStepListsDue;
          return;  // every thread: the decision is the same in all
        }
        // 3. The pair lists that are due, each item its own rows.
        if (any_due) {
          int largest = 0;
          if (own_due) {
            const MemberData md = b.members(k);
            const RowRange block = block_range(k, b.n, md.blocks, s);
            const Box box = BoxOf<Box>::make(md);
            const double cut2 = filter_range2(md);
            for (int g = block.first; g < block.last; ++g) {
              const int c = filter_row(box, cut2, fields.x, fields.x_filter, stored, counts, neighbors, capacity, g);
              if (c > largest) largest = c;
            }
          }
          items(r, 2) = largest;
          team.team_barrier();
          for (int u = 0; u < size; ++u)
            if (items(u, 2) > capacity) {
              if (r == 0) status(0) = kStepListsDue;
              return;
            }
        }
        // 4. Density, pressure and the predictor of the item's block.
        if (k >= 0) pair_block<Box>(b, density, density_scatter, k, s);
        team.team_barrier();
        // 5. Forces of the item's block (the partners' densities are all done) and the final kick.
        if (k >= 0) pair_block<Box>(b, forces, force_scatter, k, s);
        if (r == 0) status(0) = kStepDone;
      });
}
}  // namespace detail

// Whether step_launch can run the step of batch b: a host backend whose half-list passes go by row blocks
// (PairScatter::member_items) with at most one block per thread, and pair lists whose kept geometry, if
// any, is allocated (so that the kept and the read geometry agree, as in the separate launches).
template <class ExecutionSpace>
bool step_launch_applies(const ExecutionSpace& exec, const Batch<Kokkos::HostSpace>& b,
                         const NeighborList<Kokkos::HostSpace>& pairs, const PairScatter<ExecutionSpace>& density_scatter,
                         const PairScatter<ExecutionSpace>& force_scatter) {
  return pairs.half && pairs.capacity > 0 && pairs.keep_geometry == pairs.has_geometry() &&
         b.block_items <= exec.concurrency() && density_scatter.member_items(exec, b.block_items, b.blocked) &&
         force_scatter.member_items(exec, b.block_items, b.blocked);
}

// The step of batch b in one launch (step_launch_applies must hold; `scratch` has a row per thread). Returns
// kStepDone, or kStepListsDue when the host must run the lists and the rest of the step itself (the
// displacements are then in `displacement` and `displacement_filter`, as after
// kick_drift_and_displacement).
template <class Box, class Model = DefaultPairModel, class ExecutionSpace>
StepLaunchStatus step_in_one_launch(const ExecutionSpace& exec, const Batch<Kokkos::HostSpace>& b,
                                    const Fields<Kokkos::HostSpace>& f, const NeighborList<Kokkos::HostSpace>& stored,
                                    const NeighborList<Kokkos::HostSpace>& pairs,
                                    const PairScatter<ExecutionSpace>& density_scatter,
                                    const PairScatter<ExecutionSpace>& force_scatter,
                                    const ScalarView<Kokkos::HostSpace>& displacement,
                                    const ScalarView<Kokkos::HostSpace>& displacement_filter,
                                    const StepLaunchScratch<Kokkos::HostSpace>& scratch) {
  if (pairs.has_geometry())
    detail::step_launch<true, Box, Model>(exec, b, f, stored, pairs, density_scatter, force_scatter, displacement,
                                   displacement_filter, scratch);
  else
    detail::step_launch<false, Box, Model>(exec, b, f, stored, pairs, density_scatter, force_scatter, displacement,
                                    displacement_filter, scratch);
  exec.fence();
  return scratch.status(0) == kStepDone ? kStepDone : kStepListsDue;
}

}  // namespace sph
