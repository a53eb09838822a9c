#include "study/sweep.hpp"

// The driver of a sweep (study/sweep.hpp): from the plan (sweep_plan.hpp) to the jobs, the runs reused from an
// earlier start, the share of each MPI rank, the children that run the rest (sweep_engine.hpp) and the sweep
// file (sweep_file.hpp), with the progress line and the similarity checks.
#include "study/sweep.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <thread>

#include <poll.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fmt/format.h>

#include "engine/simulation.hpp"
#include "io/file_safety.hpp"
#include "io/run_file.hpp"
#include "io/text_util.hpp"
#include "study/sweep_engine.hpp"
#include "study/sweep_file.hpp"

namespace fs = std::filesystem;

namespace sph {

using sweep_detail::Child;
using sweep_detail::complete_and_matching;
using sweep_detail::drain;
using sweep_detail::Job;
using sweep_detail::plan_children;
using sweep_detail::start_child;
using sweep_detail::write_sweep_file;

namespace {

volatile std::sig_atomic_t g_sweep_signal = 0;
extern "C" void on_sweep_signal(int sig) { g_sweep_signal = sig; }

// A word for a POSIX shell: as it is when it holds only characters no shell treats specially, else in single
// quotes (a quote inside as '\'').
std::string shell_quote(const std::string& word) {
  if (!word.empty() && word.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789"
                                              "_-+./:=@%,") == std::string::npos)
    return word;
  std::string out = "'";
  for (char c : word) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

// Seconds per step of one run of the base case on one thread, timed here (for the plan's estimate).
double calibrate_seconds_per_step(const Config& base) {
  Simulation<Kokkos::Serial> sim(base);
  sim.set_streaming_velocity();
  sim.prepare();
  const auto t0 = std::chrono::steady_clock::now();
  int steps = 0;
  while (steps < 10 || std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() < 0.3) {
    sim.step();
    ++steps;
  }
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / steps;
}

}  // namespace

SweepOutcome run_sweep(const SweepSpec& spec, const SweepOptions& options) {
  std::ostream& log = options.log ? *options.log : std::cerr;
  const auto t_start = std::chrono::steady_clock::now();
  const SweepPlan plan = plan_sweep(spec, options.tier, options.seeds);
  // Ranks of an MPI start (sweep_comm.hpp): rank 0 owns the sweep file; every rank runs its share.
  const SweepComm alone;
  const SweepComm& comm = options.comm ? *options.comm : alone;
  const bool root = comm.root();
  // The cores of this rank: the node's, shared among the node's ranks.
  const int cores =
      std::max(1, static_cast<int>(std::max(1u, std::thread::hardware_concurrency())) / comm.local_size());
  const bool ensemble = options.engine != "processes";
  // Threads of each child: --threads-per-run when given; otherwise all cores for the ensemble's one child, one
  // for each process of the process engine.
  const int threads = options.threads_per_run > 0 ? options.threads_per_run : (ensemble ? cores : 1);
  const int jobs_at_once = options.jobs > 0 ? options.jobs : std::max(1, cores / threads);
  if (root) {
    const double sps = calibrate_seconds_per_step(spec.base);
    // The estimate counts the ensemble's threads as that many runs at once at the speed of one run on one
    // thread, and the ranks as that many such engines.
    log << format_plan(plan, sps, (ensemble ? threads : jobs_at_once) * comm.size());
    if (comm.size() > 1)
      log << fmt::format("[sweep] {} ranks ({} on this node), {} cores and {} thread{} per run on each\n", comm.size(),
                         comm.local_size(), cores, threads, threads == 1 ? "" : "s");
  }
  SweepOutcome outcome;
  outcome.sweep_file = (fs::path(spec.output_dir) / "sweep.h5").string();
  if (options.dry_run) return outcome;
  // One sweep per output directory: a second one fails here, before it touches a file (file_safety.hpp).
  std::unique_ptr<OutputLock> lock;
  std::int64_t lock_failed = 0;
  std::string lock_error;
  if (root) {
    try {
      fs::create_directories(fs::path(spec.output_dir) / "runs");
      lock = std::make_unique<OutputLock>(outcome.sweep_file, "the sweep file");
    } catch (const std::exception& e) {
      lock_failed = 1;
      lock_error = e.what();
    }
  }
  if (comm.max(lock_failed) != 0) {
    if (root) throw RunError(fmt::format("{} (output_dir = '{}')", lock_error, spec.output_dir), 5);
    throw RunError("sweep: rank 0 could not take the output directory (its message says why)", 5);
  }
  if (options.executable.empty() || !fs::exists(options.executable))
    throw std::runtime_error(fmt::format("sweep: the sphshear executable '{}' does not exist", options.executable));

  std::vector<Job> jobs;
  // One run per (class, seed): the class representative with packing.seed = base seed + seed index, in
  // member-NNNN-seedS.h5 (S the packing seed); similarity checks with the base seed.
  auto add_job = [&](int member, bool check, int seed_index) {
    Job j;
    j.member = member;
    j.check = check;
    j.seed_index = seed_index;
    j.config = plan.members[member].config;
    j.config.packing.seed = spec.base.packing.seed + seed_index;
    const std::string stem =
        fmt::format("member-{:04d}-seed{}", plan.members[member].index, j.config.packing.seed);
    j.toml_path = (fs::path(spec.output_dir) / "runs" / (stem + ".toml")).string();
    j.run_path = (fs::path(spec.output_dir) / "runs" / (stem + ".h5")).string();
    j.config.output.file = j.run_path;
    j.config.run.allow_long = true;
    jobs.push_back(j);
  };
  for (int id : plan.selected)
    for (int k = 0; k < plan.seeds; ++k) add_job(plan.classes[id].representative, false, k);
  for (int k : plan.checks) add_job(k, true, 0);
  outcome.runs_total = static_cast<int>(jobs.size());
  // Classes outside the tier whose runs are complete from an earlier sweep keep their results in the
  // sweep file (status 5 marks the others: outside the tier, never run).
  for (const SweepClass& c : plan.classes) {
    if (std::find(plan.selected.begin(), plan.selected.end(), c.id) != plan.selected.end()) continue;
    for (int k = 0; k < plan.seeds; ++k) {
      add_job(c.representative, false, k);
      Job& j = jobs.back();
      if (root && complete_and_matching(j)) {
        j.results = read_results(j.run_path);
        j.status = 4;
      } else {
        j.status = 5;
      }
    }
  }

  // Resume: a complete run file made from the same input is kept (rank 0 decides, and tells the others).
  std::int64_t steps_total = 0, steps_reused = 0;
  std::vector<bool> in_tier(jobs.size());
  for (std::size_t j = 0; j < jobs.size(); ++j) in_tier[j] = jobs[j].status == 0;
  for (Job& j : jobs) {
    if (j.status == 4 || j.status == 5) continue;  // outside the tier
    const std::int64_t n = plan.members[j.member].n_steps;
    steps_total += n;
    if (root && complete_and_matching(j)) {
      j.results = read_results(j.run_path);
      j.status = 4;
    } else if (root) {
      std::ofstream(j.toml_path) << to_toml(j.config);
    }
  }
  {
    std::vector<std::int64_t> status(jobs.size());
    for (std::size_t j = 0; j < jobs.size(); ++j) status[j] = jobs[j].status;
    comm.broadcast(status);
    for (std::size_t j = 0; j < jobs.size(); ++j) {
      if (!root) jobs[j].status = static_cast<int>(status[j]);
      if (in_tier[j] && jobs[j].status == 4) {
        steps_reused += plan.members[jobs[j].member].n_steps;
        ++outcome.runs_reused;
      }
    }
  }
  if (root && outcome.runs_reused > 0)
    log << fmt::format("[sweep] resuming: {} of {} runs are complete and kept\n", outcome.runs_reused, outcome.runs_total);
  if (root) write_sweep_file(outcome.sweep_file, spec, plan, jobs);

  // Job arrays: one self-contained command per pending run, for a scheduler to run; a later `sphshear sweep`
  // keeps the runs they completed.
  if (options.list_jobs) {
    if (!root) return outcome;
    int listed = 0;
    for (const Job& j : jobs) {
      if (j.status != 0) continue;
      std::string cmd = shell_quote(options.executable) + " run " + shell_quote(fs::absolute(j.toml_path).string()) +
                        " --allow-long --resume --overwrite --progress lines";
      if (options.threads_per_run > 0) cmd += fmt::format(" --kokkos-threads={}", options.threads_per_run);
      std::cout << cmd << '\n';
      ++listed;
    }
    std::cout << std::flush;
    log << fmt::format("[sweep] {} command{} for the pending runs written to stdout ({} of {} runs complete); once "
                       "they have run, `sphshear sweep` with the same file and tier collects their results\n",
                       listed, listed == 1 ? "" : "s", outcome.runs_reused, outcome.runs_total);
    return outcome;
  }

  // The pending runs shared out over the ranks. Rank 0 keeps the others' runs as running (status 1) until
  // their rank says they ended; another rank marks those not its own with status 6.
  std::vector<std::size_t> pending;
  for (std::size_t j = 0; j < jobs.size(); ++j)
    if (jobs[j].status == 0) pending.push_back(j);
  if (comm.size() > 1) {
    std::vector<std::int64_t> cost;
    for (std::size_t j : pending) cost.push_back(plan.members[jobs[j].member].n_steps);
    const std::vector<int> owner = share_out(cost, comm.size());
    int mine = 0;
    for (std::size_t p = 0; p < pending.size(); ++p) {
      if (owner[p] == comm.rank()) {
        ++mine;
        continue;
      }
      jobs[pending[p]].status = root ? 1 : 6;
    }
    if (root)
      log << fmt::format("[sweep] {} pending runs over {} ranks ({} on rank 0)\n", pending.size(), comm.size(), mine);
  }
  // On a GPU build, each rank's children use the device of its local rank (modulo the node's devices).
  std::vector<std::string> child_args;
  if (comm.size() > 1 && !Kokkos::SpaceAccessibility<Kokkos::DefaultExecutionSpace, Kokkos::HostSpace>::accessible) {
#if KOKKOS_VERSION >= 40300
    const int devices = std::max(1, Kokkos::num_devices());
    child_args.push_back(fmt::format("--kokkos-device-id={}", comm.local_rank() % devices));
#else
    child_args.push_back(fmt::format("--kokkos-device-id={}", comm.local_rank()));
#endif
  }

  // Children (study/sweep_engine.hpp): the ensemble engine runs the pending members of each compatible group as
  // one `sphshear ensemble` process (all cores, or --threads-per-run), one at a time; the process engine runs
  // one `sphshear run` per member, several at once.
  std::vector<Child> children = plan_children(jobs, ensemble);
  const int children_at_once = ensemble ? 1 : jobs_at_once;

  g_sweep_signal = 0;
  auto old_int = std::signal(SIGINT, on_sweep_signal);
  auto old_term = std::signal(SIGTERM, on_sweep_signal);
  // The progress line of rank 0: runs done, kept, failed and running, at once, then every second live and
  // every minute as log lines, and when the last child has ended.
  ProgressLine progress(options.progress, log, "", true);
  const auto t0 = std::chrono::steady_clock::now();
  std::size_t next = 0;
  int running = 0;
  std::int64_t steps_finished = 0;
  bool stopping = false;
  // A run that ended here (or, on rank 0, on another rank): its results are read from its file; rank 0 writes
  // the sweep file, another rank tells rank 0.
  auto finish_job = [&](Job& j, bool exited_ok, const std::string& why) {
    if (j.status != 1) return;
    if (exited_ok && validate_run_file(j.run_path, true).empty()) {
      j.results = read_results(j.run_path);
      j.status = 2;
      ++outcome.runs_done;
      steps_finished += plan.members[j.member].n_steps;
    } else {
      j.status = 3;
      if (j.message.empty()) j.message = why;
      ++outcome.runs_failed;
      log << fmt::format("\n[sweep{}] run of member {} (class {}, seed {}) failed: {}\n",
                         root ? std::string() : fmt::format(" rank {}", comm.rank()), plan.members[j.member].index,
                         plan.members[j.member].class_id, j.config.packing.seed, j.message);
    }
    j.steps_done = 0;
    if (root) {
      write_sweep_file(outcome.sweep_file, spec, plan, jobs);
    } else {
      SweepMessage m;
      m.kind = SweepMessage::Ended;
      m.job = static_cast<std::int64_t>(&j - jobs.data());
      m.status = j.status;
      m.text = j.message;
      comm.send(m);
    }
  };
  int ranks_finished = 0;  // on rank 0: the other ranks whose share has ended
  bool sent_finished = false;
  std::vector<std::int64_t> remote_in_flight(static_cast<std::size_t>(comm.size()), 0);
  auto last_progress_sent = t0;
  for (;;) {
    if (g_sweep_signal != 0 && !stopping) {
      stopping = true;
      for (Child& c : children)
        if (c.running) kill(c.pid, SIGTERM);
    }
    while (!stopping && running < children_at_once && next < children.size()) {
      start_child(children[next++], jobs, options.executable, threads, child_args);
      ++running;
    }
    SweepMessage m;
    while (comm.receive(m)) {
      if (m.kind == SweepMessage::Finished) {
        ++ranks_finished;
        remote_in_flight[static_cast<std::size_t>(m.from)] = 0;
      } else if (m.kind == SweepMessage::Progress) {
        remote_in_flight[static_cast<std::size_t>(m.from)] = m.steps;
      } else if (m.job >= 0 && m.job < static_cast<std::int64_t>(jobs.size())) {
        Job& j = jobs[static_cast<std::size_t>(m.job)];
        j.message = m.text;
        finish_job(j, m.status == 2, m.text);
      }
    }
    if (running == 0) {
      if (!root) {
        if (!sent_finished) {
          SweepMessage done;
          done.kind = SweepMessage::Finished;
          comm.send(done);
          sent_finished = true;
        }
        break;
      }
      if (ranks_finished >= comm.size() - 1) break;
    }
    std::vector<pollfd> fds;
    for (const Child& c : children)
      if (c.running) fds.push_back(pollfd{c.err_fd, POLLIN, 0});
    poll(fds.data(), fds.size(), comm.size() > 1 ? 200 : 500);
    for (Child& c : children) {
      if (!c.running) continue;
      for (int k : drain(c, jobs)) finish_job(jobs[c.jobs[k]], true, "");
      int wstatus = 0;
      const pid_t r = waitpid(c.pid, &wstatus, WNOHANG);
      if (r != c.pid) continue;
      for (int k : drain(c, jobs)) finish_job(jobs[c.jobs[k]], true, "");
      close(c.err_fd);
      c.running = false;
      --running;
      const int code = WIFEXITED(wstatus) ? WEXITSTATUS(wstatus) : 128 + WTERMSIG(wstatus);
      for (std::size_t j : c.jobs)
        finish_job(jobs[j], code == 0 || c.jobs.size() > 1, fmt::format("exit status {}: {}", code, c.last_lines));
    }
    const auto now = std::chrono::steady_clock::now();
    if (!root) {
      if (now - last_progress_sent > std::chrono::seconds(10)) {
        last_progress_sent = now;
        SweepMessage p;
        p.kind = SweepMessage::Progress;
        for (const Job& j : jobs)
          if (j.status == 1) p.steps += j.steps_done;
        comm.send(p);
      }
      continue;
    }
    if (progress.due(-1, 1.0, 60.0, running == 0)) {
      std::int64_t in_flight = 0;
      for (std::int64_t r : remote_in_flight) in_flight += r;
      int members_running = 0;
      for (const Job& j : jobs)
        if (j.status == 1) {
          in_flight += j.steps_done;
          ++members_running;
        }
      const double elapsed = progress.elapsed();
      const double done_steps = static_cast<double>(steps_finished + in_flight);
      const double rate = elapsed > 0 ? done_steps / elapsed : 0;
      const double left = rate > 0 ? (steps_total - steps_reused - done_steps) / rate : NAN;
      progress.show(fmt::format(
          "[sweep] runs {}/{} done ({} kept, {} failed, {} running)  {:.0f} steps/s  elapsed {}  left {}",
          outcome.runs_done + outcome.runs_reused, outcome.runs_total, outcome.runs_reused, outcome.runs_failed,
          members_running, rate, format_duration(elapsed), format_duration(left)));
    }
  }
  progress.finish();
  std::signal(SIGINT, old_int);
  std::signal(SIGTERM, old_term);
  // Every rank ends with rank 0's counts (so that every rank exits with the same status), and with the signal
  // any rank had.
  {
    std::vector<std::int64_t> counts = {outcome.runs_done, outcome.runs_failed};
    comm.broadcast(counts);
    outcome.runs_done = static_cast<int>(counts[0]);
    outcome.runs_failed = static_cast<int>(counts[1]);
    const std::int64_t sig = comm.max(g_sweep_signal);
    if (sig != 0) g_sweep_signal = static_cast<int>(sig);
  }
  if (!root) {
    outcome.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
    if (g_sweep_signal != 0) throw RunError("sweep interrupted (rank " + std::to_string(comm.rank()) + ")", 130);
    return outcome;
  }
  write_sweep_file(outcome.sweep_file, spec, plan, jobs);

  // Similarity checks against their class representative.
  for (const Job& j : jobs) {
    if (!j.check || (j.status != 2 && j.status != 4)) continue;
    const SweepMember& m = plan.members[j.member];
    const SweepMember& rep = plan.members[plan.classes[m.class_id].representative];
    const Job* rj = nullptr;
    for (const Job& q : jobs)
      if (!q.check && q.seed_index == 0 && q.member == plan.classes[m.class_id].representative) rj = &q;
    if (!rj || (rj->status != 2 && rj->status != 4)) continue;
    const NormalisedResults a = normalise(j.results, derive(j.config), j.config);
    const NormalisedResults b = normalise(rj->results, derive(rep.config), rep.config);
    double worst = 0;
    for (int k = 0; k < NormalisedResults::count; ++k) {
      if (std::isnan(a.value[k]) && std::isnan(b.value[k])) continue;  // e.g. I of a negative P_tot in both
      if (std::isnan(a.value[k]) || std::isnan(b.value[k])) {          // defined in one run only: disagree
        worst = INFINITY;
        continue;
      }
      const double diff = std::fabs(a.value[k] - b.value[k]);
      if (diff == 0) continue;
      // Standard errors of (near-)constant series can be 0: round-off of the value is the floor.
      double err = std::hypot(a.stderr_[k], b.stderr_[k]);
      if (!(err > 0)) err = 1e-12 * std::max(std::fabs(a.value[k]), std::fabs(b.value[k]));
      worst = std::max(worst, err > 0 ? diff / err : INFINITY);
    }
    outcome.similarity_deviation.emplace_back(m.index, worst);
    log << fmt::format("[sweep] similarity check: member {} vs member {} (class {}): largest difference {:.2f} "
                       "combined standard errors{}\n",
                       m.index, rep.index, m.class_id, worst, worst <= 3.0 ? "" : "  << outside the error bars");
  }
  if (!outcome.similarity_deviation.empty())
    write_sweep_file(outcome.sweep_file, spec, plan, jobs, outcome.similarity_deviation);
  outcome.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  log << fmt::format("[sweep] {} runs: {} done, {} kept from before, {} failed, in {}; sweep file {}\n",
                     outcome.runs_total, outcome.runs_done, outcome.runs_reused, outcome.runs_failed,
                     format_duration(outcome.wall_seconds), outcome.sweep_file);
  if (g_sweep_signal != 0)
    throw RunError(fmt::format("sweep interrupted by signal {}; complete runs are kept, start it again to resume",
                               static_cast<int>(g_sweep_signal)),
                   130);
  return outcome;
}

}  // namespace sph
