#include "engine/run.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdint>
#include <ctime>
#include <filesystem>
#include <iostream>
#include <limits>
#include <map>
#include <memory>
#include <sstream>
#include <vector>

#include <fmt/format.h>

#include "engine/averaging.hpp"
#include "engine/build_space.hpp"
#include "engine/checkpoint.hpp"
#include "io/file_safety.hpp"
#include "io/number_format.hpp"
#include "io/run_file.hpp"
#include "io/xdmf.hpp"
#include "engine/ensemble.hpp"
#include "engine/simulation.hpp"
#include "engine/structure.hpp"
#include "io/text_util.hpp"
#include "sphshear_config.hpp"

namespace sph {

namespace {

using Clock = std::chrono::steady_clock;

// Set by SIGINT/SIGTERM; the time loop stops at the next step, writes what it has and reports.
volatile std::sig_atomic_t g_stop_signal = 0;
extern "C" void on_stop_signal(int sig) { g_stop_signal = sig; }

// Installs the handlers for the lifetime of a run and restores the previous ones afterwards.
class SignalGuard {
 public:
  SignalGuard() {
    g_stop_signal = 0;
    old_int_ = std::signal(SIGINT, on_stop_signal);
    old_term_ = std::signal(SIGTERM, on_stop_signal);
  }
  ~SignalGuard() {
    std::signal(SIGINT, old_int_);
    std::signal(SIGTERM, old_term_);
  }

 private:
  void (*old_int_)(int);
  void (*old_term_)(int);
};

template <class E>
std::string describe_space(const E& exec) {
  const int c = exec.concurrency();
  return fmt::format("{} ({} {})", E::name(), c, c == 1 ? "thread" : "threads");
}

bool finite_sample(const Sample& s) {
  for (const Tensor* t : {&s.stress_kinetic, &s.stress_potential, &s.stress_dissipative})
    for (double x : *t)
      if (!std::isfinite(x)) return false;
  return std::isfinite(s.density_mean) && std::isfinite(s.pressure_eos_mean) && std::isfinite(s.kinetic_energy_peculiar);
}



// One member of a run: its file, averages and pending samples, and how it ended.
class MemberRun {
 public:
  MemberRun(const Config& config, const std::string& space) {
    summary.config = config;
    summary.derived = derive(config);
    summary.execution_space = space;
  }
  RunSummary summary;
  std::unique_ptr<OutputLock> lock;  // held from before packing until the run file is closed
  std::unique_ptr<RunFileWriter> file;
  std::unique_ptr<Averager> averager;
  std::string created_utc;  // of its run file: the checkpoints name it
  std::unique_ptr<CheckpointRecord> resume_from;  // the checkpoint it continues from (--resume), until restored
  Clock::time_point last_checkpoint = Clock::now();
  std::int64_t checkpoint_step = -1;  // of the last checkpoint written (or continued from)
  std::int64_t structure_interval = 1;  // steps between structure samples (structure_interval_of)
  // Structure samples in the averaging window: layer order, Q6, q6, coordination.
  std::vector<double> w_layer, w_Q6, w_q6, w_coord;
  std::vector<Sample> pending;
  Sample last_sample;  // the newest stress sample (for the progress line)
  bool has_sample = false;
  Clock::time_point last_flush = Clock::now();
  Clock::time_point started = Clock::now();
  bool failed = false, done = false;
  std::string error;
  int exit_code = 0;

  void flush(bool force) {
    if (!file || pending.empty()) return;
    if (!force && pending.size() < 256 && std::chrono::duration<double>(Clock::now() - last_flush).count() < 30.0) return;
    file->append_samples(pending);
    file->flush();
    pending.clear();
    last_flush = Clock::now();
  }
  // Stops the member: everything so far is written, the file says why.
  void fail(const std::string& reason, int code) {
    if (failed) return;
    failed = true;
    exit_code = code;
    error = reason + (file ? fmt::format(" (everything up to here is in {})", summary.file) : std::string());
    try {
      flush(true);
      if (file) file->set_status("failed: " + reason);
    } catch (const std::exception&) {
    }
  }
  // False (and the member failed) for a non-finite sample.
  bool take(const Sample& s) {
    if (!finite_sample(s)) {
      fail(fmt::format("non-finite state (NaN or Inf) at step {}, strain {:.6g}: the run is unstable", s.step, s.strain), 6);
      return false;
    }
    averager->add(s);
    if (file) pending.push_back(s);
    last_sample = s;
    has_sample = true;
    return true;
  }
};

// Steps between structure samples: output.structure_every, or 20 samples per run when it is 0.
std::int64_t structure_interval_of(const Config& c, std::int64_t n_steps) {
  if (c.output.structure_every > 0) return c.output.structure_every;
  return std::max<std::int64_t>(1, n_steps / 20);
}

// The structure of member m's current state (docs/physics.md, "Structure of a state").
template <class E>
StructureSample structure_of(Ensemble<E>& ens, int m) {
  const Derived& d = ens.derived(m);
  return measure_structure<E>(ens.positions(m), d.L, ens.offset(m), d.s, d.h, StructureOptions{}, ens.exec());
}

// Takes a structure sample of member m: into the run file, and into the window means once the averaging
// window has begun.
template <class E>
void take_structure(Ensemble<E>& ens, int m, MemberRun& r) {
  const StructureSample x = structure_of(ens, m);
  if (r.file) r.file->append_structure(ens.step_count(m), ens.strain(m), x);
  const Config& c = r.summary.config;
  const double start = c.shear.pre_strain + 0.5 * c.shear.total_strain;
  if (ens.strain(m) >= start * (1.0 - 1e-12)) {
    r.w_layer.push_back(x.layer_order);
    r.w_Q6.push_back(x.Q6_global);
    r.w_q6.push_back(x.q6_mean);
    r.w_coord.push_back(x.coordination);
  }
}

// The structure means of the window into the results, with the arrangement they give.
void add_structure_results(const MemberRun& r, Results& out) {
  auto mean = [](const std::vector<double>& v) {
    if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
    double sum = 0.0;
    for (double x : v) sum += x;
    return sum / static_cast<double>(v.size());
  };
  out.layer_order = mean(r.w_layer);
  out.Q6_global = mean(r.w_Q6);
  out.q6_mean = mean(r.w_q6);
  out.coordination = mean(r.w_coord);
  out.n_structure_averaged = static_cast<std::int64_t>(r.w_layer.size());
  out.arrangement = arrangement_of(out.layer_order);
}

// Refuses a member whose run cannot have a length (shear rate 0); RunError with the CLI's exit code.
void check_runnable(const Config& config) {
  validate(config);
  if (config.shear.shear_rate <= 0.0)
    throw RunError("shear.shear_rate = 0 gives no run length (n_steps = total_strain / (shear_rate dt)); "
                   "set shear.shear_rate > 0",
                   2);
}

// Packing and the streaming velocity of one member's initial state, in a Simulation of its own.
template <class E>
PackingOutcome initial_state(const Config& config, const E& exec, std::vector<double>& x, std::vector<double>& v,
                             double& seconds) {
  const auto tp = Clock::now();
  Simulation<E> sim(config, Boundary::LeesEdwards, exec);
  if (config.packing.start == "random") {
    sim.set_random_positions(static_cast<std::uint64_t>(config.packing.seed));
  } else {
    sim.set_lattice();
    if (config.packing.perturbation > 0.0)
      sim.perturb(config.packing.perturbation, static_cast<std::uint64_t>(config.packing.seed));
  }
  PackingOutcome out;
  sim.set_stop_flag(&g_stop_signal);
  try {
    out = sim.pack();
  } catch (const PackingInterrupted& e) {
    throw RunError(fmt::format("interrupted by signal {} during packing (nothing was written)",
                               static_cast<int>(g_stop_signal)),
                   130);
  } catch (const std::runtime_error& e) {
    throw RunError(e.what(), 4);
  }
  sim.set_streaming_velocity();
  x = sim.positions();
  v = sim.velocities();
  seconds = std::chrono::duration<double>(Clock::now() - tp).count();
  return out;
}

// The input of a run as far as its continuation must match it: where and how often checkpoints go, the step
// limit and the output path as typed may differ.
std::string resume_relevant_toml(Config c) {
  c.output.file.clear();
  c.output.checkpoint_every = 0;
  c.output.checkpoint_seconds = 0.0;
  c.run.step_limit = 0;
  c.run.allow_long = false;
  return to_toml(c);
}

// The first line in which two TOML texts of to_toml differ, as "key = value (file) against key = value
// (here)", with the section; "" when they are equal.
std::string first_difference(const std::string& stored, const std::string& here) {
  std::istringstream a(stored), b(here);
  std::string la, lb, section;
  for (;;) {
    const bool ga = static_cast<bool>(std::getline(a, la)), gb = static_cast<bool>(std::getline(b, lb));
    if (!ga && !gb) return std::string();
    if (ga && gb && la == lb) {
      if (!la.empty() && la.front() == '[') section = la.substr(1, la.find(']') - 1) + ".";
      continue;
    }
    return fmt::format("{}{} in the file, {}{} here", section, ga ? la : std::string("(nothing)"), section,
                       gb ? lb : std::string("(nothing)"));
  }
}

// What --resume does with a member whose output is `path` (locked by us): start it (Fresh), continue it from
// its checkpoint (Continue), or nothing (Complete). Throws RunError (exit status 5) when the file is not a
// run of this input and `overwrite` is not given, or when its run failed in a way a continuation repeats.
// `without_checkpoint`: Fresh because the file holds this run but no checkpoint it can continue from.
enum class ResumeKind { Fresh, Continue, Complete };
ResumeKind plan_resume(const std::string& path, const Config& config, bool overwrite,
                       std::vector<CheckpointRecord>& checkpoints, std::string& note, bool& without_checkpoint) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::exists(path, ec)) {
    note = "no run file yet: starting the run";
    return ResumeKind::Fresh;
  }
  RunFileIdentity id;
  try {
    // Checked in a child process first: the file of a killed run must not hang or crash this one.
    const std::vector<std::string> problems = validate_run_file_isolated(path, false);
    if (!problems.empty()) throw std::runtime_error(problems.front());
    id = read_run_identity(path);
  } catch (const std::exception& e) {
    if (overwrite) {
      note = "the run file cannot be read: replaced (--overwrite)";
      return ResumeKind::Fresh;
    }
    throw RunError(fmt::format("output.file = '{}' cannot be read as a run file ({}): nothing to resume; pass "
                               "--overwrite to start the run again",
                               path, e.what()),
                   5);
  }
  std::string diff;
  try {
    diff = first_difference(resume_relevant_toml(parse_config(id.input_toml, path)), resume_relevant_toml(config));
  } catch (const std::exception& e) {
    diff = fmt::format("its input cannot be read: {}", e.what());
  }
  if (!diff.empty()) {
    if (overwrite) {
      note = fmt::format("the run file holds a run of another input ({}): replaced (--overwrite)", diff);
      return ResumeKind::Fresh;
    }
    throw RunError(fmt::format("output.file = '{}' holds a run of another input ({}): --resume continues the same "
                               "run only; choose another output.file, or pass --overwrite to replace it",
                               path, diff),
                   5);
  }
  if (id.status == "complete") {
    const std::vector<std::string> problems = validate_run_file(path, true);
    if (problems.empty()) {
      note = "the run is complete: nothing to run";
      return ResumeKind::Complete;
    }
    if (!overwrite)
      throw RunError(fmt::format("output.file = '{}' says complete but is not valid ({}): pass --overwrite to run it "
                                 "again",
                                 path, problems.front()),
                     5);
    note = "the complete run file is not valid: started again (--overwrite)";
    return ResumeKind::Fresh;
  }
  if (id.status.rfind("failed: non-finite", 0) == 0) {
    if (!overwrite)
      throw RunError(fmt::format("output.file = '{}' holds a run that {}: a continuation would repeat it; pass "
                                 "--overwrite to start it again (after changing the input)",
                                 path, id.status),
                     5);
    note = "the run had failed with a non-finite state: started again (--overwrite)";
    return ResumeKind::Fresh;
  }
  std::vector<std::string> problems;
  std::vector<CheckpointRecord> found = read_checkpoints(path, derive(config).n_particles, &problems);
  checkpoints.clear();
  for (CheckpointRecord& c : found) {
    std::string other;
    try {
      other = resume_relevant_toml(parse_config(c.input_toml, checkpoint_path(path)));
    } catch (const std::exception&) {
    }
    if (c.run_created_utc == id.created_utc && other == resume_relevant_toml(config)) checkpoints.push_back(std::move(c));
  }
  if (checkpoints.empty()) {
    without_checkpoint = true;
    note = found.empty() && problems.empty() ? "no checkpoint yet: starting the run again from the beginning"
           : problems.empty()
               ? "the checkpoints belong to another run file: starting the run again from the beginning"
               : fmt::format("no checkpoint can be read ({}): starting the run again from the beginning",
                             problems.front());
    return ResumeKind::Fresh;
  }
  const CheckpointRecord& newest = checkpoints.front();
  note = fmt::format("continuing from the checkpoint at step {} of {} (written {} on {})", newest.state.step,
                     derive(config).n_steps, newest.written_utc, newest.execution_space);
  return ResumeKind::Continue;
}

}  // namespace

template <class E>
std::vector<MemberOutcome> run_ensemble(const std::vector<Config>& configs, const RunOptions& options) {
  std::ostream& log = options.log ? *options.log : std::cerr;
  const bool quiet = options.progress == ProgressMode::None;
  const bool single = configs.size() == 1;
  E exec;
  const std::string space = describe_space(exec);
  std::vector<MemberRun> runs;
  runs.reserve(configs.size());
  for (const Config& c : configs) runs.emplace_back(c, space);
  auto tag = [&](std::size_t k) { return single ? std::string() : fmt::format("member {}: ", k); };

  // SIGINT/SIGTERM from here on stop the run with a message: during packing (nothing written yet) or in the
  // time loop (everything so far kept).
  SignalGuard signals;
  // Members that cannot start fail here; the others form the ensemble. The output is locked and checked
  // before packing, so that a bad output.file fails at once.
  std::vector<int> index;  // ensemble member -> configs index
  std::vector<Config> valid;
  std::vector<std::vector<double>> x0, v0;
  // First every member's output: locked, checked and, with --resume, what is there (the checkpoints of each
  // member, newest first).
  std::vector<ResumeKind> plans(configs.size(), ResumeKind::Fresh);
  std::vector<std::vector<CheckpointRecord>> candidates(configs.size());
  std::vector<char> started_before(configs.size(), 0);  // a run file of this input, without a checkpoint
  for (std::size_t k = 0; k < configs.size(); ++k) {
    MemberRun& r = runs[k];
    try {
      check_runnable(configs[k]);
      if (!options.write_file) continue;
      const std::string& path = configs[k].output.file;
      try {
        r.lock = std::make_unique<OutputLock>(path, "output.file");
        if (options.resume) {
          // Never an input, a file of another kind or one that another process holds open.
          check_output(path, "output.file", true, run_file_schema, options.input_files);
          std::string note;
          bool without_checkpoint = false;
          plans[k] = plan_resume(path, configs[k], options.overwrite, candidates[k], note, without_checkpoint);
          started_before[k] = without_checkpoint;
          if (!quiet) log << fmt::format("[sphshear] {}--resume: {}\n", tag(k), note);
        } else {
          check_output(path, "output.file", options.overwrite, run_file_schema, options.input_files);
        }
        check_xdmf_sidecar(xdmf_sidecar_path(path));
      } catch (const OutputError& e) {
        throw RunError(e.what(), 5);
      }
    } catch (const RunError& e) {
      r.fail(e.what(), e.exit_code);
    } catch (const ConfigError& e) {
      r.fail(e.what(), 2);
    }
  }
  // A member whose run file is there but holds no checkpoint to continue from (killed before its first, or
  // between the members' writes of their first) starts again from the beginning; the members that would
  // continue do so too, so that all of them step together from step 0 as in the run that was never killed and
  // give its bits (the row blocks of a member follow the members stepping beside it). That costs at most the
  // steps to their first checkpoint. A member with no run file yet (added to the ensemble) joins the others
  // where they are instead.
  std::size_t restarted = configs.size();
  for (std::size_t k = 0; k < configs.size(); ++k)
    if (!runs[k].failed && plans[k] == ResumeKind::Fresh && started_before[k]) restarted = k;
  for (std::size_t k = 0; k < configs.size() && restarted < configs.size(); ++k)
    if (!runs[k].failed && plans[k] == ResumeKind::Continue) {
      plans[k] = ResumeKind::Fresh;
      if (!quiet)
        log << fmt::format("[sphshear] {}--resume: member {} starts again from the beginning, so this member does "
                           "too (from step 0 instead of its checkpoint at step {}), to step beside it as before\n",
                           tag(k), restarted, candidates[k].front().state.step);
    }
  // A fresh start leaves no checkpoint of an earlier run beside its file.
  for (std::size_t k = 0; k < configs.size(); ++k)
    if (!runs[k].failed && options.write_file && plans[k] == ResumeKind::Fresh) remove_checkpoints(configs[k].output.file);
  // Members that continue go on from one step where they can: the newest step they all have a checkpoint of
  // (members killed between their checkpoints: one of them has a newer one), so that the ensemble continues
  // as it ran. A member without a checkpoint of that step continues from its newest.
  std::int64_t common = -1;
  for (std::size_t k = 0; k < configs.size(); ++k)
    if (!runs[k].failed && plans[k] == ResumeKind::Continue)
      common = common < 0 ? candidates[k].front().state.step : std::min(common, candidates[k].front().state.step);
  for (std::size_t k = 0; k < configs.size(); ++k) {
    if (runs[k].failed || plans[k] != ResumeKind::Continue) continue;
    const CheckpointRecord* pick = &candidates[k].front();
    for (const CheckpointRecord& c : candidates[k])
      if (c.state.step == common) pick = &c;
    if (pick->state.step != candidates[k].front().state.step && !quiet)
      log << fmt::format("[sphshear] {}--resume: from its checkpoint at step {} instead, the step the members continue "
                         "from together\n",
                         tag(k), pick->state.step);
    runs[k].resume_from = std::make_unique<CheckpointRecord>(*pick);
  }
  candidates.clear();

  // Members whose inputs differ only in fluid.xi and output.file (calibrate's members of one seed) start from the
  // same packed state: it is packed once and shared (packing reads neither key, so the bits are the same).
  struct PackedStart {
    PackingOutcome packing;
    std::vector<double> x, v;
    std::size_t member = 0;
  };
  std::map<std::string, PackedStart> packed;
  auto packing_key = [](Config c) {
    c.fluid.xi = 1.0;
    c.output.file.clear();
    return to_toml(c);
  };

  for (std::size_t k = 0; k < configs.size(); ++k) {
    MemberRun& r = runs[k];
    if (r.failed) continue;
    try {
      if (plans[k] == ResumeKind::Complete) {
        const std::string& path = configs[k].output.file;
        try {
          r.summary.packing = read_packing(path);
          r.summary.results = read_results(path);
        } catch (const std::exception& e) {
          throw RunError(fmt::format("cannot read the complete run file '{}': {}", path, e.what()), 5);
        }
        r.summary.steps = r.summary.derived.n_steps;
        r.summary.file = path;
        r.summary.already_complete = true;
        r.lock.reset();
        r.done = true;
        continue;
      }
      std::vector<double> x, v;
      if (r.resume_from) {
        try {
          r.summary.packing = read_packing(configs[k].output.file);
        } catch (const std::exception& e) {
          throw RunError(fmt::format("cannot read /packing of '{}': {}", configs[k].output.file, e.what()), 5);
        }
        x = r.resume_from->state.x;
        v = r.resume_from->state.v;
      } else {
        const std::string key = packing_key(configs[k]);
        const auto it = packed.find(key);
        if (it != packed.end()) {
          r.summary.packing = it->second.packing;
          x = it->second.x;
          v = it->second.v;
          r.summary.packing_seconds = 0.0;
          if (!quiet)
            log << fmt::format("[sphshear] {}packing: the packed state of member {} (the same input but fluid.xi)\n",
                               tag(k), it->second.member);
        } else {
          r.summary.packing = initial_state(configs[k], exec, x, v, r.summary.packing_seconds);
          packed.emplace(key, PackedStart{r.summary.packing, x, v, k});
        }
      }
      if (g_stop_signal != 0)
        throw RunError(fmt::format("interrupted by signal {} {} (nothing was written)", static_cast<int>(g_stop_signal),
                                   r.resume_from ? "before the run continued" : "after packing"),
                       130);
      const PackingOutcome& p = r.summary.packing;
      if (!quiet && !r.resume_from && r.summary.packing_seconds > 0.0)
        log << fmt::format("[sphshear] {}packing: {} steps, max|grad Gamma| s = {:.2e}, <Gamma> = {:.8f}, resting "
                           "P_tot = {:.6g} Pa, <rho> = {:.6f} kg/m^3 ({:.2f} s)\n",
                           tag(k), p.steps, p.max_grad_gamma, p.mean_gamma, p.resting_pressure, p.resting_density_mean,
                           r.summary.packing_seconds);
      index.push_back(static_cast<int>(k));
      valid.push_back(configs[k]);
      x0.push_back(std::move(x));
      v0.push_back(std::move(v));
    } catch (const RunError& e) {
      r.fail(e.what(), e.exit_code);
    } catch (const ConfigError& e) {
      r.fail(e.what(), 2);
    }
  }
  std::vector<MemberOutcome> outcomes(configs.size());
  auto collect = [&]() {
    for (std::size_t k = 0; k < configs.size(); ++k) {
      outcomes[k].summary = runs[k].summary;
      outcomes[k].ok = runs[k].done && !runs[k].failed;
      outcomes[k].error = runs[k].error;
      outcomes[k].exit_code = runs[k].exit_code;
    }
    return outcomes;
  };
  if (valid.empty()) return collect();

  Ensemble<E> ens(valid, Boundary::LeesEdwards, exec, options.engine);
  const int K = ens.size();
  for (int m = 0; m < K; ++m) ens.set_state(m, x0[m], v0[m]);
  x0.clear();
  v0.clear();
  ens.prepare();

  for (int m = 0; m < K; ++m) {
    MemberRun& r = runs[index[m]];
    const Config& config = valid[m];
    const Derived& d = r.summary.derived;
    r.averager = std::make_unique<Averager>(config, d);
    r.structure_interval = structure_interval_of(config, d.n_steps);
    if (r.resume_from) {
      // The state, the run file cut back to the checkpoint, and the samples up to it into the averages (read
      // before the file is opened for writing). The same samples in the same order give the same sums.
      const CheckpointRecord& cp = *r.resume_from;
      const std::string& path = config.output.file;
      const std::int64_t step = cp.state.step;
      try {
        ens.restore_member_state(m, cp.state);
        // The rows up to the checkpoint: those it counted (rows after them, including any that a kill left
        // unwritten at the end, are dropped with the file's cut below).
        const std::vector<Sample> series = read_timeseries(path);
        for (std::size_t q = 0; q < series.size() && static_cast<std::int64_t>(q) < cp.timeseries_rows; ++q)
          if (series[q].step <= step) r.averager->add(series[q]);
        const StructureSeries st = read_structure(path);
        const double start = config.shear.pre_strain + 0.5 * config.shear.total_strain;
        for (std::size_t q = 0; q < st.step.size() && static_cast<std::int64_t>(q) < cp.structure_rows; ++q)
          if (st.step[q] <= step && st.strain[q] >= start * (1.0 - 1e-12)) {
            r.w_layer.push_back(st.layer_order[q]);
            r.w_Q6.push_back(st.Q6_global[q]);
            r.w_q6.push_back(st.q6_mean[q]);
            r.w_coord.push_back(st.coordination[q]);
          }
        r.file = std::make_unique<RunFileWriter>(
            RunFileWriter::continue_after(path, step, cp.timeseries_rows, cp.structure_rows));
        r.file->keep_xdmf_sidecar();
        r.created_utc = cp.run_created_utc;
        r.summary.file = path;
        r.summary.resumed_from_step = step;
        r.checkpoint_step = step;
        if (cp.execution_space != space && !quiet)
          log << fmt::format("[sphshear] {}note: the checkpoint was written on {}, the run continues on {}: the "
                             "same physics, but not the same bits as a run on one of them alone\n",
                             tag(index[m]), cp.execution_space, space);
      } catch (const std::exception& e) {
        r.file.reset();
        r.fail(fmt::format("cannot continue the run in '{}' from its checkpoint: {} (pass --overwrite with --resume "
                           "to start it again)",
                           path, e.what()),
               5);
        ens.set_active(m, false);
        continue;
      }
      r.resume_from.reset();
    } else if (options.write_file) {
      RunHeader header;
      header.config = config;
      header.derived = d;
      header.code_version = SPHSHEAR_VERSION_STRING;
      header.kokkos_version = kokkos_version_string();
      header.execution_space = space;
      header.created_utc = utc_now();
      header.packing = r.summary.packing;
      r.created_utc = header.created_utc;
      try {
        // Created as path.part and renamed into place once it holds the packed start: the run file never
        // exists without its first snapshot, and an old file (--overwrite) is replaced only now.
        const std::string& path = config.output.file;
        const std::string part = path + ".part";
        std::remove(part.c_str());  // a leftover of a killed run of ours (we hold the lock)
        r.file = std::make_unique<RunFileWriter>(part, header);
        r.file->write_snapshot(ens.snapshot(m));
        take_structure(ens, m, r);  // the packed start
        r.flush(true);
        r.file->flush();
        rename_durably(part, path);
        r.file->renamed_to(path);
        r.file->keep_xdmf_sidecar();
        r.summary.file = path;
      } catch (const std::exception& e) {
        r.file.reset();
        r.fail(fmt::format("cannot create output.file = '{}': {}", config.output.file, e.what()), 5);
        ens.set_active(m, false);
        continue;
      }
    }
    if (!quiet)
      log << fmt::format("[sphshear] {}run: N = {}, dt = {:.6g} s, {} steps to strain {}, Re = {:.4g}, Ma = {:.4g}, on "
                         "{}{}\n",
                         tag(index[m]), d.n_particles, d.dt, d.n_steps, config.shear.pre_strain + config.shear.total_strain,
                         d.Re, d.Ma, space,
                         r.summary.resumed_from_step >= 0
                             ? fmt::format(", from step {}", r.summary.resumed_from_step)
                             : std::string());
  }

  // Samples of the members due at this point, in one launch.
  auto take_samples = [&](const std::vector<int>& due) {
    if (due.empty()) return;
    const std::vector<StateSums> sums = ens.sums(due);
    for (std::size_t q = 0; q < due.size(); ++q) {
      MemberRun& r = runs[index[due[q]]];
      if (!r.take(ens.sample_from(due[q], sums[q]))) ens.set_active(due[q], false);
    }
  };
  // The first sample of the members that start here (a continued one has its samples up to its checkpoint).
  std::vector<int> fresh;
  std::int64_t total_steps = 0;
  for (int m = 0; m < K; ++m)
    if (ens.active(m)) {
      if (ens.step_count(m) == 0) fresh.push_back(m);
      total_steps += runs[index[m]].summary.derived.n_steps - ens.step_count(m);
    }
  take_samples(fresh);

  // A checkpoint of member m (docs/hdf5-schema.md, "Checkpoint files"): everything sampled so far into the run
  // file, then the member's state into a new checkpoint file renamed over the old one. A checkpoint that
  // cannot be written is reported and the run goes on (its previous checkpoint stays); a run file that cannot
  // be written stops the member. Returns whether the checkpoint was written.
  auto checkpoint = [&](int m, Clock::time_point now) {
    MemberRun& r = runs[index[m]];
    if (!r.file) return false;
    if (r.checkpoint_step == ens.step_count(m)) return true;  // this very state already
    const auto tc = Clock::now();
    try {
      r.flush(true);
      r.file->flush();
    } catch (const std::exception& e) {
      r.fail(fmt::format("cannot write the run file at step {}: {}", ens.step_count(m), e.what()), 5);
      ens.set_active(m, false);
      return false;
    }
    try {
      CheckpointRecord c;
      c.input_toml = to_toml(r.summary.config);
      c.run_created_utc = r.created_utc;
      c.code_version = SPHSHEAR_VERSION_STRING;
      c.execution_space = space;
      c.written_utc = utc_now();
      c.timeseries_rows = r.file->n_samples();
      c.structure_rows = r.file->n_structure();
      c.state = ens.member_state(m);
      write_checkpoint(r.summary.file, c);
    } catch (const std::exception& e) {
      r.last_checkpoint = now;  // tried again at the next due step, not at every step
      if (!quiet)
        log << fmt::format("[sphshear] {}warning: no checkpoint at step {}: {}; the run goes on{}\n", tag(index[m]),
                           ens.step_count(m), e.what(),
                           r.checkpoint_step >= 0 ? fmt::format(" (the newest checkpoint is of step {})", r.checkpoint_step)
                                                  : std::string());
      return false;
    }
    r.last_checkpoint = now;
    r.checkpoint_step = ens.step_count(m);
    ++r.summary.checkpoints;
    r.summary.checkpoint_seconds += std::chrono::duration<double>(Clock::now() - tc).count();
    return true;
  };

  // The progress line: of a single run its step, strain and newest stress sample (normalised, shown as
  // LAMMPS' thermo output shows pxz), a line at most every 0.2 s live and otherwise every 10 % and at least
  // every minute; of an ensemble the steps of all members together and the members done, every 0.5 s live and
  // otherwise every 10 % and at least every 15 s (a sweep reads these lines for its own progress line), with
  // a line of its own for each member that ends.
  ProgressLine progress(options.progress, log, "[sphshear] ", !single);
  const std::int64_t first_step = single ? ens.step_count(0) : 0;
  std::string stress;
  auto show_run = [&](std::int64_t step, double strain) {
    const std::int64_t total = runs[index[0]].summary.derived.n_steps;
    const int percent = total > 0 ? static_cast<int>(100 * step / total) : 100;
    if (!progress.due(percent, 0.2, 60.0, step == total)) return;
    const double elapsed = progress.elapsed();
    const double rate = elapsed > 0 ? (step - first_step) / elapsed : 0.0;
    const double left = rate > 0 ? (total - step) / rate : NAN;
    progress.show(fmt::format("step {}/{} ({:3d}%)  strain {:.3g}{}  {:.0f} steps/s  elapsed {}  left {}", step, total,
                              percent, strain, stress, rate, format_duration(elapsed), format_duration(left)));
  };
  auto show_ensemble = [&](std::int64_t done, int finished, bool force) {
    const int percent = total_steps > 0 ? static_cast<int>(100 * done / total_steps) : 100;
    if (!progress.due(percent, 0.5, 15.0, force)) return;
    const double elapsed = progress.elapsed();
    const double rate = elapsed > 0 ? done / elapsed : 0.0;
    const double left = rate > 0 ? (total_steps - done) / rate : NAN;
    progress.show(fmt::format("ensemble steps {}/{} ({:3d}%)  members done {}/{}  {:.0f} member-steps/s  elapsed {}  "
                              "left {} (at the rate so far)",
                              done, total_steps, percent, finished, K, rate, format_duration(elapsed),
                              format_duration(left)));
  };
  const auto t0 = Clock::now();
  for (int m = 0; m < K; ++m) {
    runs[index[m]].started = t0;
    runs[index[m]].last_checkpoint = t0;
  }
  std::int64_t done_steps = 0;
  int finished = 0;
  std::vector<int> due;
  // The members step on together (as many steps each) to the next step at which the host has something to do
  // for one of them: a sample, a snapshot, a structure sample, a checkpoint by steps, a last step (or a test's
  // hook). Ensemble::advance gets there without a look from the host where the steps are device-resident;
  // elsewhere it is step() after step().
  auto next_stop = [&](int m) {
    const MemberRun& r = runs[index[m]];
    const OutputConfig& o = r.summary.config.output;
    const std::int64_t k = ens.step_count(m), n = r.summary.derived.n_steps;
    auto next_multiple = [k](std::int64_t every) {
      return every > 0 ? (k / every + 1) * every : std::numeric_limits<std::int64_t>::max();
    };
    std::int64_t stop = std::min({n, next_multiple(o.sample_every), next_multiple(o.snapshot_every),
                                  next_multiple(r.structure_interval), next_multiple(o.checkpoint_every)});
    if (index[m] == 0) {
      for (const std::int64_t hook : {options.inject_nan_at_step, options.raise_sigint_at_step})
        if (hook > k) stop = std::min(stop, hook);
    }
    return std::max(stop, k + 1);
  };
  std::vector<std::int64_t> target(static_cast<std::size_t>(K)), before(static_cast<std::size_t>(K));
  while (ens.n_active() > 0) {
    std::int64_t steps = std::numeric_limits<std::int64_t>::max();
    for (int m = 0; m < K; ++m) {
      before[m] = ens.step_count(m);
      if (ens.active(m)) steps = std::min(steps, next_stop(m) - before[m]);
    }
    for (int m = 0; m < K; ++m) target[m] = ens.active(m) ? before[m] + steps : before[m];
    ens.advance(target);
    due.clear();
    for (int m = 0; m < K; ++m) {
      if (!ens.active(m)) continue;
      done_steps += ens.step_count(m) - before[m];
      MemberRun& r = runs[index[m]];
      const std::int64_t k = ens.step_count(m), n = r.summary.derived.n_steps;
      if (index[m] == 0 && k == options.inject_nan_at_step) {
        std::vector<double> v = ens.velocities(m);
        v[0] = std::numeric_limits<double>::quiet_NaN();
        ens.set_state(m, ens.positions(m), v);
      }
      if (index[m] == 0 && k == options.raise_sigint_at_step) std::raise(SIGINT);
      if (k % r.summary.config.output.sample_every == 0 || k == n) due.push_back(m);
    }
    take_samples(due);
    for (int m = 0; m < K; ++m) {
      if (!ens.active(m)) continue;
      MemberRun& r = runs[index[m]];
      const std::int64_t k = ens.step_count(m), n = r.summary.derived.n_steps;
      const std::int64_t snapshot_every = r.summary.config.output.snapshot_every;
      const bool snap = snapshot_every > 0 && k % snapshot_every == 0;
      if (r.file && snap && k != n) r.file->write_snapshot(ens.snapshot(m));
      if (snap || k % r.structure_interval == 0 || k == n) take_structure(ens, m, r);
      r.flush(false);
      if (k == n) {
        r.summary.wall_seconds = std::chrono::duration<double>(Clock::now() - r.started).count();
        r.summary.steps = n;
        const std::int64_t here = n - std::max<std::int64_t>(0, r.summary.resumed_from_step);
        r.summary.microseconds_per_step = 1e6 * r.summary.wall_seconds / std::max<std::int64_t>(1, here);
        r.summary.results = r.averager->results();
        add_structure_results(r, r.summary.results);
        if (r.summary.results.max_abs_drift > kDriftLimit && !quiet)
          log << fmt::format("[sphshear] {}warning: not stationary: {} drifts by {:.2g} combined standard errors "
                             "between the halves of the averaging window (strain {:g}..{:g}); its averages depend "
                             "on the window (docs/physics.md, \"Stationarity\")\n",
                             tag(index[m]), r.summary.results.max_drift_quantity, r.summary.results.max_abs_drift,
                             r.summary.results.averaging_start_strain,
                             r.summary.config.shear.pre_strain + r.summary.config.shear.total_strain);
        if (r.file) {
          r.flush(true);
          r.file->write_snapshot(ens.snapshot(m));
          r.file->write_results(r.summary.results);
          r.file->set_status("complete");
          r.file.reset();  // closed: other processes (a sweep) may read it from now on
          remove_checkpoints(r.summary.file);  // the run needs them no more
        }
        r.lock.reset();
        r.done = true;
        ens.set_active(m, false);
        ++finished;
        if (!single)
          progress.note(fmt::format("member {} complete: {} steps{}", index[m], n,
                                    r.summary.file.empty() ? "" : ", " + r.summary.file));
      }
    }
    // Checkpoints due: every output.checkpoint_every steps, or output.checkpoint_seconds after the last one
    // (members started together stay together: the same clock reading for all).
    const auto now = Clock::now();
    for (int m = 0; m < K; ++m) {
      if (!ens.active(m)) continue;
      const MemberRun& r = runs[index[m]];
      const OutputConfig& o = r.summary.config.output;
      const bool by_steps = o.checkpoint_every > 0 && ens.step_count(m) % o.checkpoint_every == 0;
      const bool by_time = o.checkpoint_seconds > 0.0 &&
                           std::chrono::duration<double>(now - r.last_checkpoint).count() >= o.checkpoint_seconds;
      if (by_steps || by_time) checkpoint(m, now);
    }
    for (int m = 0; m < K; ++m) {
      MemberRun& r = runs[index[m]];
      if (r.failed && !single && !r.done) {
        r.done = true;  // reported once
        progress.note(fmt::format("member {} failed: {}", index[m], r.error));
      }
    }
    if (single) {
      const MemberRun& r = runs[index[0]];
      if (r.has_sample) {
        const Sample& q = r.last_sample;
        double s_tot = 0.0, p_tot = 0.0;
        for (const Tensor* t : {&q.stress_kinetic, &q.stress_potential, &q.stress_dissipative}) {
          s_tot -= (*t)[2];  // S = -sigma_xz
          p_tot += ((*t)[0] + (*t)[4] + (*t)[8]) / 3.0;
        }
        stress = fmt::format("  S_tot/Sigma_shear {:.4g}  P_tot/Sigma_stiff {:.4g}",
                             s_tot / r.summary.derived.Sigma_shear, p_tot / r.summary.derived.Sigma_stiff);
      }
      show_run(ens.step_count(0), ens.strain(0));
    } else {
      show_ensemble(done_steps, finished, false);
    }
    if (g_stop_signal != 0) {
      progress.finish();
      for (int m = 0; m < K; ++m) {
        if (!ens.active(m)) continue;
        MemberRun& r = runs[index[m]];
        const bool written = checkpoint(m, now);
        if (r.failed) continue;  // the run file could not be written: that is the reason given
        const std::string resume =
            written ? std::string("; checkpoint written: continue with --resume")
            : r.checkpoint_step >= 0
                ? fmt::format("; no checkpoint of this step, continue with --resume from step {}", r.checkpoint_step)
                : std::string();
        r.fail(fmt::format("interrupted by signal {} at step {} of {}{}", static_cast<int>(g_stop_signal),
                           ens.step_count(m), r.summary.derived.n_steps, r.file ? resume : std::string()),
               130);
        ens.set_active(m, false);
      }
    }
  }
  if (!single) show_ensemble(done_steps, finished, true);
  for (MemberRun& r : runs)
    if (r.failed) r.done = false;
  return collect();
}

template <class E>
RunSummary run_case(const Config& config, const RunOptions& options) {
  check_runnable(config);
  const Derived d = derive(config);
  // Step limit: refuse long runs unless allowed, with an estimate from a short timing of this very case.
  if (d.n_steps > config.run.step_limit && !(options.allow_long || config.run.allow_long)) {
    Simulation<E> sim(config, Boundary::LeesEdwards, E(), options.engine);
    sim.set_streaming_velocity();
    sim.prepare();
    const auto t0 = Clock::now();
    int timed = 0;
    while (timed < 20 || std::chrono::duration<double>(Clock::now() - t0).count() < 0.2) {
      sim.step();
      ++timed;
    }
    const double per_step = std::chrono::duration<double>(Clock::now() - t0).count() / timed;
    throw RunError(fmt::format("this run needs {} steps, above run.step_limit = {}; estimated time {} at {:.0f} "
                               "steps/s measured here. Allow it with --allow-long or --set run.allow_long=true",
                               d.n_steps, config.run.step_limit, format_duration(per_step * d.n_steps),
                               1.0 / per_step),
                   3);
  }
  const std::vector<MemberOutcome> out = run_ensemble<E>({config}, options);
  if (!out[0].ok) throw RunError(out[0].error, out[0].exit_code);
  return out[0].summary;
}

std::string format_results_table(const RunSummary& r) {
  const Derived& d = r.derived;
  const Results& s = r.results;
  std::ostringstream out;
  // Values rounded to their standard errors (number_format.hpp).
  auto row = [&](const char* name, const Estimate& e, double scale, const char* scale_name, const char* unit) {
    out << fmt::format("  {:<18} {:>14} ± {:<10} {:<6} {:>12} ± {}  ({})\n", name,
                       rounded_to_error(e.value, e.stderr_), error_text(e.stderr_), unit,
                       rounded_to_error(e.value / scale, e.stderr_ / scale), error_text(e.stderr_ / scale), scale_name);
  };
  out << fmt::format("sphshear results: s = {:g} m, shear rate = {:g} 1/s, eta0 = {:g} Pa s, B = {:g} Pa\n",
                     r.config.particles.spacing, r.config.shear.shear_rate, r.config.fluid.eta0, r.config.fluid.B);
  out << fmt::format("  Re = {:.6g}, Ma = {:.6g}, Re_system = {:.6g}; N = {}, {} steps of dt = {:.6g} s\n", d.Re, d.Ma,
                     d.Re_system, d.n_particles, r.steps, d.dt);
  out << fmt::format("  averages over strain {:g}..{:g} ({} samples{}), standard errors by block averaging\n",
                     s.averaging_start_strain, r.config.shear.pre_strain + r.config.shear.total_strain,
                     s.n_samples_averaged,
                     r.config.shear.pre_strain > 0 ? fmt::format("; pre-shear to strain {:g} discarded",
                                                                 r.config.shear.pre_strain)
                                                   : std::string());
  out << fmt::format("  {:<18} {:>14} {:>13} {:<6} {:>12}\n", "quantity", "value", "stderr", "unit", "normalised");
  row("S_kin", s.S_kin, d.Sigma_shear, "/ Sigma_shear", "Pa");
  row("S_pot", s.S_pot, d.Sigma_shear, "/ Sigma_shear", "Pa");
  row("S_diss", s.S_diss, d.Sigma_shear, "/ Sigma_shear", "Pa");
  row("S_tot", s.S_tot, d.Sigma_shear, "/ Sigma_shear", "Pa");
  row("P_tot", s.P_tot, d.Sigma_stiff, "/ Sigma_stiff", "Pa");
  row("<P_eos>", s.pressure_eos_mean, d.Sigma_stiff, "/ Sigma_stiff", "Pa");
  row("<rho>", s.density_mean, r.config.fluid.rho0, "/ rho0", "kg/m3");
  row("I", s.I, 1.0, "inertial number", "-");
  if (std::isnan(s.max_abs_drift))
    out << "  stationarity: not measured (fewer than 16 samples in the window)\n";
  else
    out << fmt::format("  stationarity: largest drift {:.2g} combined standard errors ({}) between the halves of the "
                       "window: {}\n",
                       s.max_abs_drift, s.max_drift_quantity,
                       s.max_abs_drift > kDriftLimit ? "NOT stationary" : "stationary");
  if (s.n_structure_averaged > 0)
    out << fmt::format("  structure over the window ({} samples): layer order {:.3g}, Q6 {:.3g}, <q6> {:.3g}, "
                       "coordination {:.3g}: {}\n",
                       s.n_structure_averaged, s.layer_order, s.Q6_global, s.q6_mean, s.coordination, s.arrangement);
  out << fmt::format("  packing: {} steps, resting P_tot = {:.6g} Pa, <Gamma> = {:.8f}\n", r.packing.steps,
                     r.packing.resting_pressure, r.packing.mean_gamma);
  if (r.already_complete) {
    out << "  (complete before: read from the run file, nothing ran)\n";
  } else {
    out << fmt::format("  time loop: {:.2f} s, {:.1f} us/step, {:.3g} particle-steps/s on {}{}\n", r.wall_seconds,
                       r.microseconds_per_step, d.n_particles * 1e6 / r.microseconds_per_step, r.execution_space,
                       r.resumed_from_step >= 0 ? fmt::format(" (continued from step {})", r.resumed_from_step)
                                                : std::string());
    if (r.checkpoints > 0)
      out << fmt::format("  checkpoints: {} written in {:.3f} s ({:.2g} % of the time loop)\n", r.checkpoints,
                         r.checkpoint_seconds, 100.0 * r.checkpoint_seconds / std::max(r.wall_seconds, 1e-9));
  }
  if (!r.file.empty()) out << "  run file: " << r.file << "\n";
  return out.str();
}

Json run_summary_json(const RunSummary& r) {
  const Derived& d = r.derived;
  const Results& s = r.results;
  // Each estimate with its error and unit, its normalised value, and its drift between the window's halves.
  auto estimate = [](const Estimate& e, const char* unit, double scale, const char* scale_name) {
    Json q = quantity(e.value, e.stderr_, unit);
    q.set("normalised", e.value / scale).set("normalised_stderr", e.stderr_ / scale).set("normalised_by", scale_name);
    q.set("drift", e.drift);
    return q;
  };
  Json results = Json::object();
  results.set("S_kin", estimate(s.S_kin, "Pa", d.Sigma_shear, "Sigma_shear"));
  results.set("S_pot", estimate(s.S_pot, "Pa", d.Sigma_shear, "Sigma_shear"));
  results.set("S_diss", estimate(s.S_diss, "Pa", d.Sigma_shear, "Sigma_shear"));
  results.set("S_tot", estimate(s.S_tot, "Pa", d.Sigma_shear, "Sigma_shear"));
  results.set("P_tot", estimate(s.P_tot, "Pa", d.Sigma_stiff, "Sigma_stiff"));
  results.set("pressure_eos_mean", estimate(s.pressure_eos_mean, "Pa", d.Sigma_stiff, "Sigma_stiff"));
  results.set("density_mean", estimate(s.density_mean, "kg/m^3", r.config.fluid.rho0, "rho0"));
  results.set("I", estimate(s.I, "1", 1.0, "1"));
  Json j = Json::object();
  j.set("schema", "sphshear-run-summary/1");
  j.set("input", Json::object()
                     .set("spacing", with_unit(r.config.particles.spacing, "m"))
                     .set("shear_rate", with_unit(r.config.shear.shear_rate, "1/s"))
                     .set("eta0", with_unit(r.config.fluid.eta0, "Pa s"))
                     .set("B", with_unit(r.config.fluid.B, "Pa"))
                     .set("rho0", with_unit(r.config.fluid.rho0, "kg/m^3")));
  j.set("dimensionless", Json::object().set("Re", d.Re).set("Ma", d.Ma).set("Re_system", d.Re_system));
  j.set("scales", Json::object()
                      .set("Sigma_shear", with_unit(d.Sigma_shear, "Pa"))
                      .set("Sigma_stiff", with_unit(d.Sigma_stiff, "Pa"))
                      .set("Sigma_inert", with_unit(d.Sigma_inert, "Pa")));
  j.set("n_particles", static_cast<long long>(d.n_particles));
  j.set("steps", static_cast<long long>(r.steps));
  j.set("dt", with_unit(d.dt, "s"));
  j.set("averaging", Json::object()
                         .set("start_strain", s.averaging_start_strain)
                         .set("end_strain", r.config.shear.pre_strain + r.config.shear.total_strain)
                         .set("n_samples", static_cast<long long>(s.n_samples_averaged)));
  j.set("results", results);
  j.set("stationarity", Json::object()
                            .set("max_abs_drift", s.max_abs_drift)
                            .set("quantity", s.max_drift_quantity)
                            .set("limit", kDriftLimit)
                            .set("stationary", std::isnan(s.max_abs_drift) ? Json() : Json(s.max_abs_drift <= kDriftLimit)));
  j.set("structure", Json::object()
                         .set("n_samples", static_cast<long long>(s.n_structure_averaged))
                         .set("layer_order", s.layer_order)
                         .set("Q6_global", s.Q6_global)
                         .set("q6_mean", s.q6_mean)
                         .set("coordination", s.coordination)
                         .set("arrangement", s.arrangement));
  j.set("packing", Json::object()
                       .set("steps", static_cast<long long>(r.packing.steps))
                       .set("converged", r.packing.converged)
                       .set("resting_pressure", with_unit(r.packing.resting_pressure, "Pa"))
                       .set("mean_gamma", r.packing.mean_gamma));
  j.set("timing", Json::object()
                      .set("already_complete", r.already_complete)
                      .set("time_loop", with_unit(r.wall_seconds, "s"))
                      .set("per_step", with_unit(r.microseconds_per_step * 1e-6, "s"))
                      .set("execution_space", r.execution_space)
                      .set("resumed_from_step", r.resumed_from_step >= 0 ? Json(static_cast<long long>(r.resumed_from_step))
                                                                        : Json())
                      .set("checkpoints", static_cast<long long>(r.checkpoints)));
  j.set("run_file", r.file.empty() ? Json() : Json(r.file));
  j.set("xdmf_file", r.file.empty() ? Json() : Json(xdmf_sidecar_path(r.file)));
  return j;
}

RunSummary run_case_default(const Config& config, const RunOptions& options) {
  return run_case<BuildExecutionSpace>(config, options);
}

std::vector<MemberOutcome> run_ensemble_default(const std::vector<Config>& configs, const RunOptions& options) {
  return run_ensemble<BuildExecutionSpace>(configs, options);
}

std::string default_execution_space_description() { return describe_space(BuildExecutionSpace()); }

#define SPHSHEAR_RUN(E)                                                 \
  template RunSummary run_case<E>(const Config&, const RunOptions&); \
  template std::vector<MemberOutcome> run_ensemble<E>(const std::vector<Config>&, const RunOptions&);
SPHSHEAR_FOR_EACH_EXECUTION_SPACE(SPHSHEAR_RUN)
#undef SPHSHEAR_RUN

}  // namespace sph
