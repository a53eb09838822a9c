// Parameter sweeps (`sphshear sweep FILE.toml`): the plan of study/sweep_plan.hpp (a grid of (s, shear_rate,
// eta0, B) restricted by Re_system, grouped into classes of equal (Re, Ma) whose normalised results are the
// same; each class runs once per seed, packing.seed, the seed ensemble) run in child processes of the sphshear
// binary (study/sweep_engine.hpp): by default one process runs all pending members together through the
// ensemble engine, or one process per member, several at once; a sweep started again reuses every run that is
// complete and redoes only the others. The sweep file (study/sweep_file.hpp) holds the classes and results.
#pragma once

#include <iosfwd>
#include <string>
#include <utility>
#include <vector>

#include "engine/run.hpp"
#include "study/sweep_comm.hpp"
#include "study/sweep_engine.hpp"  // child_environment
#include "study/sweep_plan.hpp"

namespace sph {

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

}  // namespace sph
