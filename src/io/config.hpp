// Input of one run: the TOML keys of docs/input.md, validated, plus the quantities derived from them.
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace sph {

// Thrown for any bad input: the message names the key, the value and the allowed range.
struct ConfigError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct ParticlesConfig {
  std::int64_t n_per_side = 10;
  double spacing = 1.0e-4;
  double h_over_s = 1.0;
};
struct FluidConfig {
  double rho0 = 1000.0;
  double eos_exponent = 7.0;
  double B = 4.0e2;
  double eta0 = 0.1;
  double xi = 23.9;
  double epsilon = 0.01;
  std::string kernel = "cubic_spline";  // the kernel function W: "cubic_spline" (Eq. 3) or "wendland_c2"
  std::string viscosity = "cleary";     // the viscous pair force: "cleary" (Eq. 6) or "morris"
};
struct ShearConfig {
  double shear_rate = 1000.0;
  double total_strain = 50.0;  // measured run length (strain), after the pre-shear
  double pre_strain = 0.0;     // strain run first and discarded (not averaged) before the measured run
};
struct PackingConfig {
  std::string start = "random";  // "random" (uniform positions) or "lattice" (simple cubic, perturbed by `perturbation`)
  double perturbation = 0.0;
  std::int64_t seed = 1;
  double tolerance = 1.0e-10;
  std::int64_t max_steps = 200000;
};
struct OutputConfig {
  std::string file = "run.h5";
  std::int64_t sample_every = 10;
  std::int64_t snapshot_every = 0;
  std::int64_t structure_every = 0;  // steps between structure samples (0: 20 per run)
  // A checkpoint (docs/hdf5-schema.md, "Checkpoint files") every checkpoint_every steps (0: none by steps) and
  // whenever checkpoint_seconds of wall time have passed since the last one (0: none by time); both 0: none.
  std::int64_t checkpoint_every = 0;
  double checkpoint_seconds = 120.0;
};
struct RunConfig {
  std::int64_t step_limit = 2000000;
  bool allow_long = false;
  double neighbor_skin = 0.3;  // in units of h; 0: neighbour list rebuilt every step
  std::string pair_list = "auto";  // "auto", "half" or "full" (see uses_half_list)
  std::string reorder = "auto";    // "auto", "cells" or "never" (see uses_reorder)
  std::int64_t min_window_samples = 16;  // fewest stress samples the averaging window may hold
};

struct Config {
  ParticlesConfig particles;
  FluidConfig fluid;
  ShearConfig shear;
  PackingConfig packing;
  OutputConfig output;
  RunConfig run;
};

// Parses TOML text (every key optional; absent keys keep the defaults above). Unknown sections or keys,
// wrong types and out-of-range values throw ConfigError naming the key. `origin` names the source in messages.
Config parse_config(const std::string& toml_text, const std::string& origin = "input");
// Reads and parses a file (ConfigError if it cannot be read).
Config load_config_file(const std::string& path);
// The embedded default input (inputs/default.toml compiled into the binary).
Config default_config();
// Applies "section.key=value" overrides in order; the value is parsed as a TOML value of the key's type
// (strings may be given bare). Throws ConfigError for unknown keys, bad syntax or wrong types, naming the
// override. Ranges are not checked here (an intermediate state may be out of range): callers run validate()
// after all overrides.
void apply_overrides(Config& config, const std::vector<std::string>& overrides);
// Checks every value and the cross-key conditions (2h < L/2, ...) and the method's range
// (check_method_range); throws ConfigError on the first failure.
void validate(const Config& config);
// The method's range, for a case with a shear rate (docs/input.md, "The method's range"): Ma = shear_rate s / c
// at most kMaxMach, a strain per time step shear_rate dt at most kMaxStrainPerStep, and an averaging window of
// at least run.min_window_samples stress samples. Throws ConfigError with the numbers and what to change.
inline constexpr double kMaxMach = 0.3;
inline constexpr double kMaxStrainPerStep = 0.05;
void check_method_range(const Config& config);
// run.neighbor_skin as used: reduced, if need be, so that the list range (2 + skin) h stays below L/2 (small
// boxes with large h/s); a performance setting, so this never changes results beyond round-off.
double effective_neighbor_skin(const Config& config);
// run.pair_list as used: "half" and "full" as given; "auto" is half on host backends (each pair once, its
// contribution scattered to both particles without atomics) and full on GPUs (each pair gathered twice, no
// atomics). Like the skin, a performance setting: it changes results only at round-off level.
bool uses_half_list(const Config& config, bool host_backend);
// run.reorder as used: "cells" puts a member's particles in the order of the cells of its stored list at every
// kReorderBuilds-th build, so that the particles of a cell, and so the neighbours that a warp gathers, stay
// close in memory as the shear mixes the lattice order; "never" keeps the order of the start. "auto" is
// cells on GPUs and never on host backends (slower there: docs/performance.md). A performance setting: the
// particles' order changes the order of the sums, so results change only at round-off level.
bool uses_reorder(const Config& config, bool host_backend);
inline constexpr std::int64_t kReorderBuilds = 10;
// The resolved configuration as TOML text; parse_config(to_toml(c)) reproduces c exactly.
std::string to_toml(const Config& config);
// Every input key as "section.key", in the order of docs/input.md and to_toml().
std::vector<std::string> config_key_names();

// Quantities that follow from a configuration (SI units; docs/physics.md gives the formulas).
struct Derived {
  double s, h, L, volume;
  std::int64_t n_particles;
  double mass;
  double sound_speed;   // c_s = sqrt(gamma B / rho0)
  double dt;            // min(0.25 h/c_s, 0.05 h^2 rho0/eta0)
  std::int64_t n_steps; // ceil((pre_strain + total_strain) / (shear_rate dt)); 0 when shear_rate = 0 (see below)
  double Re, Ma, Re_system;
  double Sigma_inert, Sigma_shear, Sigma_stiff;
};
// With shear_rate = 0 the run length cannot come from a strain: n_steps is then 0 and callers that run such
// a case (tests) choose the step count themselves.
Derived derive(const Config& config);

}  // namespace sph
