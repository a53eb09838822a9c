// Plain host-side records that a run produces and the HDF5 run file stores (docs/hdf5-schema.md).
#pragma once

#include <array>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "io/config.hpp"

namespace sph {

using Tensor = std::array<double, 9>;  // row-major 3x3: t[3*a + b] = T_ab, axes x (gradient), y, z (flow)

// Outcome of the Colagrossi packing that precedes a run.
struct PackingOutcome {
  std::int64_t steps = 0;          // packing steps taken (0: the start already met the tolerance)
  bool converged = false;
  double max_grad_gamma = 0.0;     // max_i |grad Gamma_i| s at the end
  double max_speed = 0.0;          // max_i |u_i| in units of s per unit packing time at the end
  double mean_gamma = 0.0;         // <Gamma_i> = <s^3 sum_j W_ij> at the end
  double resting_pressure = 0.0;   // P_tot = tr(sigma)/3 of the packed state at rest [Pa]
  double resting_density_mean = 0.0;  // <rho_i> of the packed state [kg/m^3]
};

// Everything written once when a run file is created.
struct RunHeader {
  Config config;
  Derived derived;
  std::string code_version;
  std::string kokkos_version;
  std::string execution_space;  // name and concurrency, e.g. "OpenMP (2 threads)"
  std::string created_utc;      // ISO 8601
  PackingOutcome packing;
};

// One stress sample on a synchronised state (positions and velocities of the same time).
struct Sample {
  std::int64_t step = 0;
  double time = 0.0, strain = 0.0;
  Tensor stress_kinetic{}, stress_potential{}, stress_dissipative{};  // pressure tensors [Pa]
  double density_mean = 0.0;            // <rho_i> [kg/m^3]
  double pressure_eos_mean = 0.0;       // <P_i> [Pa]
  double kinetic_energy_peculiar = 0.0; // sum_i m |c_i|^2 / 2 [J]
  // Row blocks of the run's half lists when the sample was taken (MemberData::blocks, docs/physics.md §4;
  // 1 for full lists): the run's last bits depend on them. 0 = not recorded (samples that did not come from
  // the engine, and files written before the column existed).
  std::int64_t row_blocks = 0;
};

// Everything the continuation of one member of the engine depends on besides its configuration
// (Ensemble::member_state and restore_member_state; docs/hdf5-schema.md, "Checkpoint files"): the state of the
// step, and the positions and steps at which its neighbour lists were built and filtered, from which the
// same lists are made again. Positions n x 3, row-major, as the engine holds them (wrapped into the box).
struct MemberState {
  std::int64_t step = 0;
  std::int64_t build_step = 0, builds = 0;    // the stored list's last build, and builds so far
  std::int64_t filter_step = 0, filters = 0;  // the pair list's last filter, and filters so far
  std::int64_t row_blocks = 1;                // row blocks of the lists (MemberData::blocks)
  std::int64_t reorders = 0;                  // reorderings of the particles so far (run.reorder)
  double dt = 0.0;
  std::vector<double> x, v, a;                // positions, velocities, accelerations of the step
  std::vector<double> x_ref, x_filter;        // positions at the build and at the filter
  // The particles' order in the engine's memory (run.reorder): order[s] is the particle held in slot s;
  // empty for the order of the start (slot s holds particle s). The fields above are by particle.
  std::vector<int> order;
};

// A stored state; every field is evaluated on exactly these positions and velocities.
struct Snapshot {
  std::int64_t step = 0;
  double time = 0.0, strain = 0.0, lees_edwards_offset = 0.0;
  std::int64_t n_particles = 0;
  std::vector<double> position, velocity, acceleration;  // n_particles x 3, row-major
  std::vector<double> density, pressure;                 // n_particles
  Tensor stress_kinetic{}, stress_potential{}, stress_dissipative{};
};

struct Estimate {
  double value = 0.0;
  double stderr_ = 0.0;  // standard error of the time average (block averaging)
  // Stationarity: (mean of the window's second half - mean of its first half) / (combined standard error of the
  // two halves). |drift| <= kDriftLimit is what a stationary series gives; NaN when not measured (fewer than 16
  // samples in the window, or a series that is constant to round-off).
  double drift = std::numeric_limits<double>::quiet_NaN();
};

// A run whose averaged quantities drift by more than this many combined standard errors between the two halves
// of its averaging window is reported as not stationary (docs/physics.md, "Stationarity"). Not 3: each half's
// error comes from as few as 8 blocks, so the statistic has heavier tails than a normal variable, and with five
// quantities per run a limit of 3 flags stationary runs now and then (docs/initial-state.md counts them).
inline constexpr double kDriftLimit = 4.0;

// The arrangement of a state from its layer order over the averaging window (docs/physics.md, "Structure of a
// state"): "layered" at or above kLayeredOrder, "disordered" below, "unknown" without a measurement.
inline constexpr double kLayeredOrder = 0.5;
inline const char* arrangement_of(double layer_order) {
  if (!(layer_order == layer_order)) return "unknown";  // NaN
  return layer_order >= kLayeredOrder ? "layered" : "disordered";
}

// Time averages over the stationary second half.
struct Results {
  Estimate S_kin, S_pot, S_diss, S_tot, P_tot, density_mean, pressure_eos_mean, I;
  double averaging_start_strain = 0.0;
  std::int64_t n_samples_averaged = 0;
  // The largest |drift| of S_kin, S_pot, S_diss, P_tot and <rho> (NaN if none was measured), and the name of
  // the quantity that has it.
  double max_abs_drift = std::numeric_limits<double>::quiet_NaN();
  std::string max_drift_quantity;
  // Structure over the averaging window: the means of the run's structure samples in it (docs/physics.md,
  // "Structure of a state"; NaN without any), and the arrangement they give (arrangement_of).
  double layer_order = std::numeric_limits<double>::quiet_NaN();
  double Q6_global = std::numeric_limits<double>::quiet_NaN();
  double q6_mean = std::numeric_limits<double>::quiet_NaN();
  double coordination = std::numeric_limits<double>::quiet_NaN();
  std::int64_t n_structure_averaged = 0;
  std::string arrangement = "unknown";
  Tensor stress_kinetic_mean{}, stress_potential_mean{}, stress_dissipative_mean{};
};

}  // namespace sph
