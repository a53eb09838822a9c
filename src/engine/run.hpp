// One whole run: packing, shear run, sampling, averaging and the HDF5 run file, with progress, a step limit,
// and safe stops (non-finite state, SIGINT/SIGTERM) that keep everything written so far.
#pragma once

#include <cstdint>
#include <iosfwd>
#include <stdexcept>
#include <string>
#include <vector>

#include "engine/engine_options.hpp"
#include "io/config.hpp"
#include "io/json.hpp"
#include "io/progress.hpp"
#include "io/run_record.hpp"

namespace sph {

struct RunOptions {
  ProgressMode progress = ProgressMode::Auto;
  bool allow_long = false;     // also allowed by run.allow_long in the input
  bool write_file = true;      // false: no HDF5 output (tests, benchmarks)
  // An existing output.file is refused unless overwrite (and then only if it is a sphshear run file that no
  // other process holds open); an output.file that is one of input_files is always refused (file_safety.hpp).
  bool overwrite = false;
  // Continue each member's run from the checkpoint beside its output.file (docs/hdf5-schema.md, "Checkpoint
  // file") when the file holds an interrupted run of the same input; start it when there is none (no file, or
  // no checkpoint yet); report it when it is complete. A file of another input is refused, or with overwrite
  // replaced.
  bool resume = false;
  std::vector<std::string> input_files;
  std::ostream* log = nullptr; // where progress and log lines go (default std::cerr)
  EngineOptions engine;        // how the engine runs its steps (speed only; src/engine/ensemble.hpp)
  // Fault injection for tests (0: never): after this step, make one velocity NaN, or raise SIGINT.
  std::int64_t inject_nan_at_step = 0;
  std::int64_t raise_sigint_at_step = 0;
};

struct RunSummary {
  Config config;
  Derived derived;
  PackingOutcome packing;
  Results results;
  std::int64_t steps = 0;
  double wall_seconds = 0.0;      // time loop only (packing excluded)
  double packing_seconds = 0.0;
  double microseconds_per_step = 0.0;
  std::string file;               // run file written ("" if none)
  std::string execution_space;
  std::int64_t resumed_from_step = -1;  // the checkpoint's step when the run was continued (-1: started here)
  bool already_complete = false;        // --resume found the run complete: nothing ran
  std::int64_t checkpoints = 0;         // checkpoints written by this process
  double checkpoint_seconds = 0.0;      // wall time they took (part of wall_seconds)
};

// The run was refused or stopped; the message is one line for the user. `exit_code` is what the CLI returns.
struct RunError : std::runtime_error {
  RunError(const std::string& what, int code) : std::runtime_error(what), exit_code(code) {}
  int exit_code;
};

// How one member of an ensemble run ended: ok, or the one-line reason and the CLI's exit code for it.
struct MemberOutcome {
  RunSummary summary;
  bool ok = false;
  std::string error;
  int exit_code = 0;
};

// Runs several configurations at once through the ensemble engine (src/engine/ensemble.hpp): each member is packed,
// then all step together; each writes its own run file and drops out when it reaches its n_steps. A member
// that cannot start or fails (bad input, packing, output file, non-finite state) stops alone; SIGINT/SIGTERM
// stop all, with everything written. The members must share n_per_side, h_over_s, run.neighbor_skin and run.pair_list
// (std::invalid_argument otherwise). No step limit here (callers decide). Fault injection applies to member 0.
template <class E>
std::vector<MemberOutcome> run_ensemble(const std::vector<Config>& configs, const RunOptions& options = RunOptions());
std::vector<MemberOutcome> run_ensemble_default(const std::vector<Config>& configs,
                                                const RunOptions& options = RunOptions());

// Runs a validated configuration on execution space E (an instantiated one: see simulation.hpp).
template <class E>
RunSummary run_case(const Config& config, const RunOptions& options = RunOptions());

// Runs on the execution space this build was configured for (SPHSHEAR_BACKEND).
RunSummary run_case_default(const Config& config, const RunOptions& options = RunOptions());

// "OpenMP (2 threads)" and the like, for the execution space this build runs on.
std::string default_execution_space_description();

// The results table printed at the end of a run.
std::string format_results_table(const RunSummary& summary);
// The same results as one JSON object (`run --json`; docs/output.md): every value with its standard error and
// unit, the normalised values, the stationarity, the structure, the packing and the timing.
Json run_summary_json(const RunSummary& summary);

}  // namespace sph
