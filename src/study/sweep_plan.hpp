// The plan of a parameter sweep (`sphshear sweep FILE.toml`, docs/sweep.md): the sweep file's TOML read into
// a SweepSpec (sweep_spec.cpp), the grid of (s, shear_rate, eta0, B) restricted by Re_system, grouped into
// classes of equal (Re, Ma) whose normalised results are the same (docs/physics.md, similarity), and the
// classes of a tier, each to run once per seed. Running it is study/sweep.hpp.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "io/config.hpp"
#include "io/run_record.hpp"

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
