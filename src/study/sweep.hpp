// Parameter sweeps (`sphshear sweep FILE.toml`): a grid of (s, shear_rate, eta0, B) restricted by
// Re_system, grouped into classes of equal (Re, Ma) whose normalised results are the same (docs/physics.md,
// similarity); each class runs once per seed (packing.seed; the seed ensemble), in child processes of the sphshear binary: by default one process runs
// all pending members together through the ensemble engine, or one process per member, several at once; a
// sweep started again reuses every run that is complete and redoes only the others.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "io/config.hpp"
#include "engine/run.hpp"
#include "study/sweep_comm.hpp"

namespace sph {

struct SweepSpec {
  std::string name = "sweep";
  std::string output_dir;          // run files and the sweep file go here (relative paths: to the sweep file)
  Config base;                     // every member's configuration before the grid values
  std::vector<double> spacing, shear_rate, eta0, B;
  double max_re_system = 10.0;     // keep combinations with Re_system <= this
  std::map<std::string, std::int64_t> tiers;  // tier name -> step cap per run (<= 0: no cap)
  std::string default_tier = "smoke";
  std::int64_t similarity_checks = 0;          // extra members per selected class run as checks
  std::int64_t seeds = 3;                      // runs per class: packing.seed = base seed + 0 .. seeds - 1
};

// Reads a sweep TOML file (docs/sweep.md). Throws ConfigError naming the key for bad input.
SweepSpec load_sweep_spec(const std::string& path);
SweepSpec parse_sweep_spec(const std::string& toml_text, const std::string& origin, const std::string& base_dir);

struct SweepMember {
  int index = 0;                   // position in the full grid (0 .. product of the list sizes - 1)
  double spacing = 0, shear_rate = 0, eta0 = 0, B = 0;
  double Re = 0, Ma = 0, Re_system = 0;
  int class_id = -1;
  std::int64_t n_steps = 0;
  Config config;                   // the member's full configuration
};

struct SweepClass {
  int id = 0;
  double Re = 0, Ma = 0;
  std::int64_t n_steps = 0;
  std::vector<int> members;        // indices into SweepPlan::members
  int representative = 0;          // the member that runs for the class
};

struct SweepPlan {
  int grid_size = 0;               // all combinations
  std::vector<SweepMember> members;  // those kept (Re_system <= max)
  std::vector<SweepClass> classes;   // ordered by n_steps, then Re, then Ma
  std::string tier;
  std::int64_t step_cap = 0;       // <= 0: none
  std::vector<int> selected;       // class ids in the tier
  std::vector<int> checks;         // member indices run as similarity checks
  int seeds = 1;                   // runs per selected class (packing.seed, packing.seed + 1, ...)
};

// Expands the grid, filters by Re_system, groups classes (Re and Ma equal to 1e-9 relative) and selects the
// tier's classes (n_steps <= cap), each to run with `seeds` seeds (0: the spec's). Throws ConfigError for an
// unknown tier or seeds outside 1..100.
SweepPlan plan_sweep(const SweepSpec& spec, const std::string& tier, int seeds = 0);

struct SweepOptions {
  std::string tier;                // empty: the spec's default tier
  int jobs = 0;                    // runs at once (0: one per core)
  int threads_per_run = 0;         // Kokkos threads of each run; 0: one per run (processes), all cores (ensemble)
  std::string engine = "ensemble"; // "ensemble": compatible members in one process, stepped together (all cores);
                                   // "processes": one process per member, `jobs` at once
  int seeds = 0;                   // runs per class (0: the spec's [sweep] seeds)
  bool dry_run = false;            // print the plan only
  bool list_jobs = false;          // write the pending runs' inputs and print one command per run, run nothing
  const SweepComm* comm = nullptr; // the ranks of an MPI start (sweep_comm.hpp); nullptr: this process alone
  std::string executable;          // the sphshear binary that runs the members
  ProgressMode progress = ProgressMode::Auto;
  std::ostream* log = nullptr;     // default std::cerr
};

struct SweepOutcome {
  int runs_total = 0, runs_reused = 0, runs_done = 0, runs_failed = 0;
  double wall_seconds = 0;
  std::string sweep_file;
  // For each similarity check: the largest |difference| / combined standard error over the normalised
  // results, against the class's representative.
  std::vector<std::pair<int, double>> similarity_deviation;
};

SweepOutcome run_sweep(const SweepSpec& spec, const SweepOptions& options);

// The environment of the sweep's children: the sweep's own, with OMP_PROC_BIND=false, and GOMP_SPINCOUNT=1000
// (kShortSpinCount, openmp_wait.hpp) where short_spin_waits_apply() (docs/sweep.md).
std::vector<std::string> child_environment();

// The plan as a table (classes, members, steps, estimated time at `seconds_per_step` per run and `jobs`).
std::string format_plan(const SweepPlan& plan, double seconds_per_step, int jobs);

// Normalised results of a run (what equal (Re, Ma) makes equal), in a fixed order with names.
struct NormalisedResults {
  static constexpr int count = 8;
  static const char* const names[count];  // "S_kin_over_Sigma_shear", ... (HDF5 dataset names)
  double value[count];
  double stderr_[count];
};
NormalisedResults normalise(const Results& results, const Derived& derived, const Config& config);

}  // namespace sph
