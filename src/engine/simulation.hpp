// One periodic SPH cell under homogeneous shear: an ensemble of one member (src/engine/ensemble.hpp), which advances
// it with the velocity Verlet scheme of docs/physics.md, plus the preparation of its initial state (lattice,
// perturbation, packing, streaming velocity).
#pragma once

#include <csignal>
#include <cstdint>
#include <stdexcept>
#include <vector>

#include <Kokkos_Core.hpp>

#include "io/config.hpp"
#include "engine/ensemble.hpp"
#include "io/run_record.hpp"
#include "sph_params.hpp"
#include "stress.hpp"
#include "types.hpp"

namespace sph {

template <class ExecutionSpace>
class Simulation {
 public:
  using execution_space = ExecutionSpace;
  using memory_space = typename ExecutionSpace::memory_space;

  explicit Simulation(const Config& config, Boundary boundary = Boundary::LeesEdwards,
                      const ExecutionSpace& exec = ExecutionSpace(), const EngineOptions& options = EngineOptions());

  const Config& config() const { return ens_.config(0); }
  const Derived& derived() const { return ens_.derived(0); }
  int n_particles() const { return ens_.particles_per_member(); }

  // ---- Initial state ----
  // Simple cubic lattice x = -L/2 + (i + 1/2) s, at rest.
  void set_lattice();
  // Positions uniform in the box (each component uniform in [-L/2, L/2), seeded), at rest: the random start.
  void set_random_positions(std::uint64_t seed);
  // Adds a seeded random displacement, uniform in [-amplitude, amplitude] s per component, and wraps.
  void perturb(double amplitude, std::uint64_t seed);
  // Colagrossi packing (kernels/packing.hpp) from the current positions; leaves the particles at rest and
  // reports the resting pressure of the packed state. Throws std::runtime_error if it does not converge or
  // collapses (pairs of particles: docs/physics.md, "Packing"), and PackingInterrupted as soon as the stop
  // flag (set_stop_flag) is non-zero.
  PackingOutcome pack();
  // A flag (a signal handler's) that pack() polls every step; nullptr: none.
  void set_stop_flag(const volatile std::sig_atomic_t* flag) { stop_flag_ = flag; }
  // v = u(x) = shear_rate x e_z.
  void set_streaming_velocity();
  // Positions and velocities from host arrays (n x 3, row-major); positions are wrapped into the box.
  void set_state(const std::vector<double>& x, const std::vector<double>& v) { ens_.set_state(0, x, v); }
  // Time step to use instead of derived().dt (tests), before the first step.
  void set_time_step(double dt) { ens_.set_time_step(0, dt); }
  // Sets the step counter (tests: a strain, hence a Lees–Edwards offset, without integrating).
  void set_step(std::int64_t step) { ens_.set_step(0, step); }
  double time_step() const { return ens_.time_step(0); }

  // ---- Time integration ----
  // Densities, pressures and accelerations of the current state; call once before the first step and after
  // any set_* call.
  void prepare() { ens_.prepare(); }
  void step() { ens_.step(); }
  bool keeps_pair_geometry() const { return ens_.keeps_pair_geometry(); }
  std::int64_t step_count() const { return ens_.step_count(0); }
  double time() const { return ens_.time(0); }
  double strain() const { return ens_.strain(0); }
  // Lees–Edwards offset delta = (shear_rate L t) mod L, from the step count.
  double offset() const { return ens_.offset(0); }
  std::int64_t list_builds() const { return ens_.list_builds(0); }
  void set_step_timer(StepTimer* timer) { ens_.set_step_timer(timer); }
  // Row blocks of the half list (Ensemble::set_row_blocks; 0: automatic), from the next rebuild on.
  void set_row_blocks(int blocks) { ens_.set_row_blocks(blocks); }
  int row_blocks() const { return ens_.row_blocks(0); }
  // A step in one launch where it applies (Ensemble::set_one_launch), and how many steps ran so.
  void set_one_launch(bool on) { ens_.set_one_launch(on); }
  std::int64_t one_launch_steps() const { return ens_.one_launch_steps(); }
  std::int64_t pair_list_filters() const { return ens_.pair_list_filters(0); }

  // ---- Measurement (all on the synchronised state: positions and velocities of the same time) ----
  StateSums sums() { return ens_.sums(0); }
  Sample sample() { return ens_.sample(0); }
  Snapshot snapshot() { return ens_.snapshot(0); }
  // Pressure tensors [Pa] (sums / V).
  static Tensor to_tensor(const Tensor3& t, double inv_volume) { return sph::to_tensor(t, inv_volume); }

  // ---- Access for tests and output ----
  std::vector<double> positions() const { return ens_.positions(0); }
  std::vector<double> velocities() const { return ens_.velocities(0); }
  std::vector<double> accelerations() const { return ens_.accelerations(0); }
  std::vector<double> densities() const { return ens_.densities(0); }
  std::vector<double> pressures() const { return ens_.pressures(0); }
  // Exact neighbour list of the current positions as sorted index lists (rebuilt from the current state).
  std::vector<std::vector<int>> neighbor_sets() { return ens_.neighbor_sets(0); }

  SPHParams params() const { return ens_.params(0); }
  Ensemble<ExecutionSpace>& ensemble() { return ens_; }

 private:
  Ensemble<ExecutionSpace> ens_;
  const volatile std::sig_atomic_t* stop_flag_ = nullptr;
};

// pack() saw its stop flag set.
struct PackingInterrupted : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// The execution spaces this build instantiates Simulation for.
#define SPHSHEAR_SIMULATION(E) extern template class Simulation<E>;
SPHSHEAR_FOR_EACH_EXECUTION_SPACE(SPHSHEAR_SIMULATION)
#undef SPHSHEAR_SIMULATION

}  // namespace sph
