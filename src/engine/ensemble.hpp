// The time-stepping engine: K independent shear cells (members) with the same particle count, stored in one
// set of batched Views and advanced by one set of kernel launches per step (kernels/batch.hpp). Each member
// keeps its own parameters, time step, step count, Lees–Edwards offset and neighbour lists; members can be
// switched off (a finished run drops out of the launches). A single run is an ensemble of one member
// (src/engine/simulation.hpp), so both go through exactly the same code.
//
// Launches per step: kick_drift with the rebuild test (kick_drift alone with skin 0), density (with
// pressure, predictor and the pair geometry when kept), forces (with the final kick): 3 on the usual step
// with full lists, 5 with half lists run by rows (density and forces each split into a pair launch and a
// per-particle launch), 3 with half lists by row blocks (host backends), and 1 on host backends with at
// most one row block per thread (kernels/step_launch.hpp: the whole step in one launch, with barriers),
// independent of K. The pair-list filter (neighbor_filter) adds one when a member's pair list is due
// (not in the single launch, which filters in place), and the list rebuild when a member needs it
// (bin_count, bin_offsets, bin_fill, bin_sort, neighbor_list and two fills). A sample adds one (stress).
// On devices advance() runs the steps device-resident instead: 9 launches a step with full lists, 11 with
// half lists, the list decisions and builds on the device, no copy and no synchronisation between the
// host's looks (docs/physics.md §5).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Kokkos_Core.hpp>

#include "batch.hpp"
#include "cell_list.hpp"
#include "engine/engine_options.hpp"
#include "io/config.hpp"
#include "engine/device_emulation.hpp"
#include "engine/pair_model_names.hpp"
#include "pair_scatter.hpp"
#include "io/run_record.hpp"
#include "step_launch.hpp"
#include "stress.hpp"
#include "types.hpp"

namespace sph {

enum class Boundary {
  LeesEdwards,  // the shear cell
  Periodic      // plain periodic in all directions (reference for tests; equal to LeesEdwards at rate 0)
};

// Simple cubic lattice x = -L/2 + (i + 1/2) s of a configuration (n x 3, row-major).
std::vector<double> lattice_positions(const Config& config);

// Pressure tensor [Pa] from a sum before the 1/V.
Tensor to_tensor(const Tensor3& t, double inv_volume);

// Optional per-phase wall times of step() (benchmarks): each phase is fenced and timed when a timer is set.
constexpr double kGeometryBytesPerThread = 16.0 * 1024 * 1024;

// The pair skin of the pair list filtered from a stored list of skin `skin` (both in units of h): the pair
// list holds the pairs within (2 + pair skin) h and is filtered again only when a pair within 2h could be
// missing from it, so that the filter, a pass over the whole stored list, does not run every step. It takes
// a third of the skin, at most 0.1 (docs/physics.md §4); 0 with skin 0.
inline double pair_skin(double skin) { return skin > 0.3 ? 0.1 : skin / 3.0; }
// The choice for pair lists of `rows` x `capacity` entries on `threads` threads of a host (or a device).
inline bool keep_pair_geometry(PairGeometry mode, double rows, double capacity, int threads, bool host) {
  if (mode != PairGeometry::Auto) return mode == PairGeometry::Keep;
  return host && 40.0 * rows * capacity <= kGeometryBytesPerThread * threads;
}

struct StepTimer {
  double kick_drift = 0.0, displacement = 0.0, rebuild = 0.0;
  double filter = 0.0;   // the pair lists filtered from the stored ones (when due)
  double density = 0.0;  // density, pressure, predictor (and the pair geometry when kept)
  double forces = 0.0;   // forces and the final kick
  std::int64_t steps = 0, rebuilds = 0, filters = 0;
  double total() const { return kick_drift + displacement + rebuild + filter + density + forces; }
};

// MemorySpace holds the fields and lists: the execution space's own (the default), or, in the tests, an
// emulated device space on a host (src/engine/device_emulation.hpp) whose engine takes the device paths.
template <class ExecutionSpace, class MemorySpace = typename ExecutionSpace::memory_space>
class Ensemble {
 public:
  using execution_space = ExecutionSpace;
  using memory_space = MemorySpace;

  // All members must have the same particle count and the same number of cells per side (n_per_side,
  // h_over_s and run.neighbor_skin equal); throws std::invalid_argument otherwise. Particles start on the
  // lattice at rest.
  explicit Ensemble(const std::vector<Config>& configs, Boundary boundary = Boundary::LeesEdwards,
                    const ExecutionSpace& exec = ExecutionSpace(), const EngineOptions& options = EngineOptions());

  int size() const { return static_cast<int>(members_.size()); }
  int particles_per_member() const { return n_; }
  const Config& config(int k) const { return members_[k].config; }
  const Derived& derived(int k) const { return members_[k].derived; }
  SPHParams params(int k) const { return members_[k].params; }
  const ExecutionSpace& exec() const { return exec_; }
  // All members' particle fields (member k's particle i is entry k n + i).
  const Fields<memory_space>& fields() const { return f_; }

  // ---- State of one member ----
  // Positions and velocities from host arrays (n x 3, row-major); positions are wrapped into the box.
  void set_state(int k, const std::vector<double>& x, const std::vector<double>& v);
  std::vector<double> positions(int k) const;
  std::vector<double> velocities(int k) const;
  std::vector<double> accelerations(int k) const;
  std::vector<double> densities(int k) const;
  std::vector<double> pressures(int k) const;
  void set_time_step(int k, double dt) { members_[k].dt = dt; }
  double time_step(int k) const { return members_[k].dt; }
  void set_step(int k, std::int64_t step) { members_[k].step = step; }
  std::int64_t step_count(int k) const { return members_[k].step; }
  double time(int k) const { return static_cast<double>(members_[k].step) * members_[k].dt; }
  double strain(int k) const { return members_[k].rate * members_[k].dt * static_cast<double>(members_[k].step); }
  // Lees–Edwards offset delta = (shear_rate L t) mod L, from the step count (0 for periodic boxes).
  double offset(int k) const;
  // Builds of the stored neighbour list so far (the first one included).
  std::int64_t list_builds(int k) const { return members_[k].builds; }
  std::int64_t pair_list_filters(int k) const { return members_[k].filters; }
  // The particles' order in memory (run.reorder, uses_reorder): entry s is the particle held in slot s of
  // member k (the identity until a reordering). Every host-side view of a member (positions(), snapshots,
  // member_state(), ...) is by particle, whatever the order.
  std::vector<int> particle_order(int k) const;
  bool reorders(int k) const { return members_[k].reorder; }

  // The state member k continues from (MemberState), for a checkpoint; on the synchronised state after a step
  // (or prepare()).
  MemberState member_state(int k) const;
  // Puts member k back into a state of member_state(), after prepare(): its step, fields and neighbour lists
  // become those of the state, its lists made again from the recorded positions at the recorded steps, so that
  // on the same backend and thread count the next steps give the same bits as the steps that followed the
  // state where it was taken. Throws std::invalid_argument for a state of another particle count or time step.
  void restore_member_state(int k, const MemberState& state);

  // ---- Which members step ----
  void set_active(int k, bool active);
  bool active(int k) const { return members_[k].active; }
  int n_active() const;

  // ---- Time integration ----
  // Neighbour lists, densities, pressures and accelerations of every member's current state; call before the
  // first step and after any set_* call.
  void prepare();
  // One velocity Verlet step of every active member.
  void step();
  // Steps every active member until its step count reaches target[k] (size() entries; a member at or past its
  // target does not step). Where the device-resident step applies (resident_steps_apply: a device's memory
  // space, the emulated one included, with a skin and no step timer) the steps make no copy and no
  // synchronisation: the kick launch advances each member's record and decides on its lists, the build and
  // filter launches run every step for the members that need them (docs/physics.md §5), and the host reads
  // the members back every check_every() steps and at the end, and completes the step of a member whose
  // stored list outgrew its room. Launches per step: 9 with full lists (kick, bin_count, bin_offsets,
  // bin_fill, bin_sort, neighbor_list, neighbor_filter, density, forces), 11 with half lists (a pair launch
  // and a reading launch each for density and forces). Elsewhere step() for the members below their
  // targets, one step at a time. Each member gets the same bits as from step() in a loop (run.reorder aside:
  // resident steps reorder at the host's look, which moves the round-off).
  void advance(const std::vector<std::int64_t>& target);
  bool resident_steps_apply() const;
  // The most steps between two looks of the host in advance() (EngineOptions::check_every).
  void set_check_every(int steps);
  int check_every() const { return check_every_; }
  // Device-resident steps (each advancing every member of the batch that steps) and the host's looks so far.
  std::int64_t resident_steps() const { return resident_steps_; }
  std::int64_t resident_checks() const { return resident_checks_; }
  // Tests: the resident build treats a row of more than `entries` entries as an overflow of the stored list
  // (0: the list's capacity), so that the host's completion of the step can be exercised.
  void set_resident_overflow_limit(int entries) { resident_overflow_limit_ = entries; }
  // A step timer times each phase, fenced; the step then runs as a launch per phase (never in one launch).
  void set_step_timer(StepTimer* timer) { timer_ = timer; }
  // Whether a step may run as one launch where that applies (kernels/step_launch.hpp: host backends with half
  // lists by row blocks, at most one block per thread, and a skin). The same bits either way. Default: true,
  // unless EngineOptions::one_launch is false.
  void set_one_launch(bool on) { one_launch_ = on; }
  bool one_launch() const { return one_launch_; }
  // Steps that ran whole in one launch so far (every member of the batch at once counts one).
  std::int64_t one_launch_steps() const { return one_launch_steps_; }
  // Row blocks of the half lists (MemberData::blocks, kernels/batch.hpp): 0 (the default) chooses them
  // from the threads and the active members (next_row_blocks); S > 0 fixes them (half lists on host
  // backends only; 1 = none). A member whose blocks differ from the chosen ones is rebuilt at its next
  // step. A member's results depend on its blocks, not on the thread count.
  void set_row_blocks(int blocks);
  // The row blocks of member k's current lists.
  int row_blocks(int k) const { return members_[k].blocks; }

  // ---- Measurement (on the synchronised state) ----
  std::vector<StateSums> sums(const std::vector<int>& members);
  StateSums sums(int k) { return sums(std::vector<int>{k})[0]; }
  Sample sample_from(int k, const StateSums& s) const;
  Sample sample(int k) { return sample_from(k, sums(k)); }
  // The state of member k with the accelerations of (x, v) itself (not of the integrator's predictor).
  Snapshot snapshot(int k);
  // The exact neighbour list of member k's current positions as sorted local index lists.
  std::vector<std::vector<int>> neighbor_sets(int k);
  // The pairs within 2h of the pair list in use (as the last step or prepare() left it), as sorted local
  // index lists.
  std::vector<std::vector<int>> current_neighbor_sets(int k) const;
  // Whether the pair lists keep each entry's pair geometry for the force launch (PairGeometry; decided in
  // prepare() for PairGeometry::Auto).
  bool keeps_pair_geometry() const { return exact_.keep_geometry; }
  // Whether the lists are half lists (each pair once; run.pair_list and uses_half_list).
  bool half_lists() const { return half_; }

 private:
  struct Member {
    Config config;
    Derived derived;
    SPHParams params;
    double dt = 0.0;
    double rate = 0.0;  // shear rate of the box (0 for periodic)
    double list_cutoff = 0.0;
    double pair_range = 0.0;  // 2h + pair_skin(skin) h
    std::int64_t step = 0;
    std::int64_t build_step = 0;
    std::int64_t builds = 0;
    std::int64_t filter_step = 0;
    std::int64_t filters = 0;
    int blocks = 1;  // row blocks of its current lists (MemberData::blocks)
    bool active = true;
    bool reorder = false;  // run.reorder (uses_reorder)
    std::int64_t reorders = 0;  // reorderings so far: the next comes at the build (reorders + 1) kReorderBuilds
    bool geometry_unfilled = false;  // its rows of the kept pair geometry hold nothing (restore_member_state)
  };
  // The row blocks for the next rebuild (set_row_blocks).
  int next_row_blocks() const;
  template <class F>
  void with_box(F&& f) const;
  // f(PairModel<K, V>{}) for the members' fluid.kernel and fluid.viscosity (kernels/pair_model.hpp).
  template <class F>
  void with_model(F&& f) const;
  void write_member_table();
  // Member k's record at its current step (the host-driven form: target = step, kPhaseInStep).
  MemberData record_of(int k) const;
  Batch<memory_space> batch_of(const std::vector<int>& members, IndexView<memory_space>& storage);
  void count_blocks(Batch<memory_space>& b, const std::vector<int>& members) const;
  // The members whose pair lists are due, after rebuilding the stored lists that are (from the
  // displacements of the step's kick_drift launch unless force or skin 0).
  std::vector<int> update_lists(const std::vector<int>& members, bool force);
  void lists_due(const std::vector<int>& members, std::vector<int>& rebuild, std::vector<int>& refilter) const;
  bool step_in_one_launch_applies(const Batch<memory_space>& b, const std::vector<int>& members) const;
  void rebuild_lists(const std::vector<int>& members);
  void rebuild_lists(const std::vector<int>& members, int blocks);
  // Rows [k n, (k+1) n) of an n x 3 View from host values by particle, as they are (no wrapping).
  void write_rows(const VectorView<memory_space>& view, int k, const std::vector<double>& values);
  // Member k's rows of a View as host values by particle (n x 3 row-major, or n).
  std::vector<double> rows3(const VectorView<memory_space>& view, int k) const;
  std::vector<double> rows1(const ScalarView<memory_space>& view, int k) const;
  // The members' particles in the order of the cells of a cell list built now (run.reorder).
  void reorder_by_cells(const std::vector<int>& members);
  void exact_lists_and_density(const Batch<memory_space>& batch, const std::vector<int>& refilter, bool predict);
  std::vector<int> active_members() const;
  void step_members(const std::vector<int>& members);
  // The device-resident records of all members (their counters, target, phase kPhaseInStep) and one step of
  // the batch's members; the host's look at them (their counters back, overflows completed).
  void write_resident_table(const std::vector<std::int64_t>& target);
  void resident_step(const Batch<memory_space>& b);
  void read_resident_table(const std::vector<std::int64_t>& target);
  // The members due for a reordering at their next build (run.reorder).
  bool reorder_due(int k) const;
  std::vector<int> all_members() const;

  std::vector<Member> members_;
  Boundary boundary_;
  ExecutionSpace exec_;
  int n_ = 0;
  CellGrid grid_{};  // cells of the stored list (the same for every member)
  double skin_ = 0.0;  // in units of h
  bool half_ = false;  // half neighbour lists (run.pair_list, uses_half_list)
  std::string kernel_, viscosity_;  // the members' fluid.kernel and fluid.viscosity
  int row_blocks_ = 0;  // set_row_blocks (0: automatic)
  int max_row_blocks_ = 1;  // the most row blocks a member can get (threads on hosts with half lists, else 1)
  PairGeometry geometry_mode_ = PairGeometry::Auto;
  StepTimer* timer_ = nullptr;
  bool one_launch_ = true;
  std::int64_t one_launch_steps_ = 0;
  int check_every_ = 16;
  std::int64_t resident_steps_ = 0, resident_checks_ = 0;
  int resident_overflow_limit_ = 0;
  StepLaunchScratch<Kokkos::HostSpace> step_scratch_;  // of the step in one launch (host backends)

  Fields<memory_space> f_;
  IndexView<memory_space> order_;  // slot -> particle (within its member), particle_order
  std::vector<int> order_host_;    // its copy on the host
  Fields<memory_space> reorder_scratch_;  // x, v, a, rho, p of a reordering (allocated at the first)
  IndexView<memory_space> order_scratch_;
  Kokkos::View<MemberData*, memory_space> table_;
  typename Kokkos::View<MemberData*, memory_space>::HostMirror table_host_;
  IndexView<memory_space> task_storage_, rebuild_storage_, sample_storage_, filter_storage_;
  ScalarView<memory_space> displacement_, displacement_filter_;
  Kokkos::View<StateSums*, memory_space> sums_;
  CellList<memory_space> cells_;
  NeighborList<memory_space> stored_, exact_;
  PairScatter<ExecutionSpace> density_scatter_, force_scatter_;  // with half lists
};

#define SPHSHEAR_ENSEMBLE(E) extern template class Ensemble<E>;
SPHSHEAR_FOR_EACH_EXECUTION_SPACE(SPHSHEAR_ENSEMBLE)
#undef SPHSHEAR_ENSEMBLE
#ifdef SPHSHEAR_HAS_DEVICE_EMULATION
extern template class Ensemble<Kokkos::Serial, EmulatedDeviceSpace>;
#ifdef KOKKOS_ENABLE_OPENMP
extern template class Ensemble<Kokkos::OpenMP, EmulatedDeviceSpaceOpenMP>;
#endif
#endif

}  // namespace sph
