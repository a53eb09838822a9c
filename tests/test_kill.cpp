// Runs that survive SIGKILL: `run`, `ensemble` and `sweep` killed again and again (during packing, in the time
// loop, in the middle of a checkpoint write), each time continued with --resume (a sweep by starting it
// again), until they finish. After every kill each run file and checkpoint left must be readable and every
// complete run must still be complete with the same results; at the end the run files must equal, bit for
// bit, those of the same commands run without a kill.
#include <algorithm>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include <fcntl.h>
#include <sys/file.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include "engine/checkpoint.hpp"
#include "io/run_file.hpp"
#include "test_util.hpp"

extern char** environ;

namespace fs = std::filesystem;

namespace {

const std::string kExe = std::string(SPHSHEAR_BINARY_DIR) + "/sphshear";

// Starts the program with `args` in `dir` (stdout and stderr appended to dir/log), with `extra_env` added.
pid_t spawn(const fs::path& dir, const std::vector<std::string>& args, const std::vector<std::string>& extra_env) {
  std::vector<std::string> env = {"OMP_PROC_BIND=false"};
  for (char** e = environ; *e != nullptr; ++e)
    if (std::string(*e).rfind("OMP_PROC_BIND=", 0) != 0) env.emplace_back(*e);
  env.insert(env.end(), extra_env.begin(), extra_env.end());
  std::vector<std::string> all = {kExe};
  all.insert(all.end(), args.begin(), args.end());
  std::vector<char*> argv, envp;
  for (std::string& a : all) argv.push_back(a.data());
  argv.push_back(nullptr);
  for (std::string& e : env) envp.push_back(e.data());
  envp.push_back(nullptr);
  const std::string log = (dir / "log").string();
  const pid_t pid = fork();
  if (pid == 0) {
    if (chdir(dir.c_str()) != 0) _exit(126);
    const int fd = open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    if (fd >= 0) {
      dup2(fd, STDOUT_FILENO);
      dup2(fd, STDERR_FILENO);
    }
    execve(kExe.c_str(), argv.data(), envp.data());
    _exit(127);
  }
  return pid;
}

// The exit status, or 128 + the signal.
int wait_for(pid_t pid) {
  int raw = 0;
  if (waitpid(pid, &raw, 0) != pid) return -1;
  return WIFEXITED(raw) ? WEXITSTATUS(raw) : 128 + WTERMSIG(raw);
}

int run_to_end(const fs::path& dir, const std::vector<std::string>& args) { return wait_for(spawn(dir, args, {})); }

using sph::test::run_files;

// The checks after a kill: every run file readable (its schema, every dataset), every checkpoint generation
// readable, and every run complete before still complete with the same S_diss.
void check_survivors(const fs::path& dir, std::map<std::string, double>& complete, std::int64_t n_particles) {
  for (const fs::path& f : run_files(dir)) {
    const std::vector<std::string> problems = sph::validate_run_file(f.string(), false);
    ASSERT_TRUE(problems.empty()) << f << ": " << problems.front();
    for (const std::string& cp : {sph::checkpoint_path(f.string()), f.string() + ".checkpoint.prev"}) {
      if (fs::exists(cp)) {
        EXPECT_NO_THROW(sph::read_checkpoint(cp, n_particles)) << cp;
      }
    }
    const auto it = complete.find(f.string());
    if (it != complete.end()) {
      ASSERT_TRUE(sph::validate_run_file(f.string(), true).empty()) << f << " was complete";
      EXPECT_EQ(sph::read_results(f.string()).S_diss.value, it->second) << f;
    } else if (sph::read_status(f.string()) == "complete") {
      complete[f.string()] = sph::read_results(f.string()).S_diss.value;
    }
  }
}

// Everything of two run files that the run computed, bit for bit.
void expect_same(const fs::path& a, const fs::path& b) {
  SCOPED_TRACE(b.string());
  const std::vector<sph::Sample> sa = sph::read_timeseries(a.string()), sb = sph::read_timeseries(b.string());
  ASSERT_EQ(sa.size(), sb.size());
  for (std::size_t i = 0; i < sa.size(); ++i) {
    ASSERT_EQ(sa[i].step, sb[i].step);
    ASSERT_EQ(sa[i].stress_potential, sb[i].stress_potential) << "sample " << i;
    ASSERT_EQ(sa[i].stress_dissipative, sb[i].stress_dissipative) << "sample " << i;
    ASSERT_EQ(sa[i].stress_kinetic, sb[i].stress_kinetic) << "sample " << i;
  }
  EXPECT_EQ(sph::read_structure(a.string()).g_r, sph::read_structure(b.string()).g_r);
  const std::vector<std::int64_t> steps = sph::read_snapshot_steps(a.string());
  ASSERT_EQ(steps, sph::read_snapshot_steps(b.string()));
  const sph::Snapshot pa = sph::read_snapshot(a.string(), steps.back()), pb = sph::read_snapshot(b.string(), steps.back());
  EXPECT_EQ(pa.position, pb.position);
  EXPECT_EQ(pa.velocity, pb.velocity);
  const sph::Results ra = sph::read_results(a.string()), rb = sph::read_results(b.string());
  EXPECT_EQ(ra.S_kin.value, rb.S_kin.value);
  EXPECT_EQ(ra.S_pot.value, rb.S_pot.value);
  EXPECT_EQ(ra.S_diss.value, rb.S_diss.value);
  EXPECT_EQ(ra.S_diss.stderr_, rb.S_diss.stderr_);
  EXPECT_EQ(ra.P_tot.value, rb.P_tot.value);
}

// 216 particles, 30 000 to 60 000 steps (a few seconds), a checkpoint every 150 steps, so that some of the
// kills fall into a checkpoint write; packing from a random start (about 0.6 s). Under the sanitizers, about
// ten times slower, a fifth of the steps still leaves room for the 22 starts (each goes on for at least one
// checkpoint and at most 150 ms more).
#ifdef SPHSHEAR_TESTS_SANITIZED
#define SPHSHEAR_KILL_STRAIN "60.0"
#else
#define SPHSHEAR_KILL_STRAIN "300.0"
#endif
const char* const kCase =
    "[particles]\nn_per_side = 6\n[shear]\ntotal_strain = " SPHSHEAR_KILL_STRAIN "\nshear_rate = 1000.0\n"
    "[output]\nsample_every = 2\nsnapshot_every = 3000\nstructure_every = 1000\ncheckpoint_every = 150\n";

void write_case(const fs::path& path, const std::string& file, double shear_rate) {
  std::string text = kCase;
  text.replace(text.find("shear_rate = 1000.0"), 19, "shear_rate = " + std::to_string(shear_rate));
  std::ofstream(path) << text << "file = '" << file << "'\n";
}

struct KillCounts {
  int kills = 0, in_packing = 0, in_loop = 0, in_checkpoint = 0, finished_first = 0;
};

// The newest checkpoint step of any run below dir (-1: none).
std::int64_t newest_checkpoint(const fs::path& dir, std::int64_t n_particles) {
  std::int64_t newest = -1;
  for (const fs::path& f : run_files(dir))
    for (const sph::CheckpointRecord& c : sph::read_checkpoints(f.string(), n_particles))
      newest = std::max(newest, c.state.step);
  return newest;
}

// Waits until no run below dir is held (its lock taken by a live process): a sweep's children get SIGTERM
// when it dies and stop at their next step, with a checkpoint.
void wait_until_unlocked(const fs::path& dir) {
  const auto t0 = std::chrono::steady_clock::now();
  for (bool locked = true; locked && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(20);) {
    locked = false;
    for (const auto& e : fs::recursive_directory_iterator(dir))
      if (e.path().extension() == ".lock" && e.path().filename() != "sweep.h5.lock") {
        // A lock file of a killed process stays behind; it is held only while its process lives.
        const int fd = open(e.path().c_str(), O_RDONLY);
        if (fd >= 0) {
          locked = locked || flock(fd, LOCK_EX | LOCK_NB) != 0;
          close(fd);
        }
      }
    if (locked) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

// Starts `args` (a command that a second start continues) 22 times and kills it each time: twice early (in
// packing), twice from inside its second checkpoint write (SPHSHEAR_TEST_KILL_IN_CHECKPOINT), the other times
// with SIGKILL a varying 0-150 ms after its newest checkpoint has moved on (so that every start makes progress
// whatever the speed of the machine, and the kills fall on every part of the loop). The survivors are checked
// after each kill; then the command runs to its end.
KillCounts kill_again_and_again(const fs::path& dir, const std::vector<std::string>& args, std::int64_t n_particles) {
  KillCounts c;
  std::map<std::string, double> complete;
  for (int i = 1; i <= 22; ++i) {
    const bool early = i <= 2, in_checkpoint = i == 6 || i == 15;
    const bool no_file_yet = run_files(dir).empty();
    std::vector<std::string> env;
    if (in_checkpoint) env.emplace_back("SPHSHEAR_TEST_KILL_IN_CHECKPOINT=2");
    const std::int64_t before = newest_checkpoint(dir, n_particles);
    const pid_t pid = spawn(dir, args, env);
    if (!in_checkpoint) {
      if (early) {
        std::this_thread::sleep_for(std::chrono::milliseconds(i == 1 ? 60 : 250));
      } else {
        const auto t0 = std::chrono::steady_clock::now();
        while (newest_checkpoint(dir, n_particles) <= before && waitpid(pid, nullptr, WNOHANG) == 0 &&
               std::chrono::steady_clock::now() - t0 < std::chrono::seconds(30))
          std::this_thread::sleep_for(std::chrono::milliseconds(5));
        std::this_thread::sleep_for(std::chrono::milliseconds((i * 37) % 150));
      }
      ::kill(pid, SIGKILL);
    }
    const int status = wait_for(pid);
    if (status == 0) {
      ++c.finished_first;
    } else if (in_checkpoint) {
      // A run or an ensemble dies by its own SIGKILL; a sweep whose child did so ends with status 1.
      EXPECT_TRUE(status == 128 + SIGKILL || status == 1) << "start " << i << ": status " << status;
      ++c.kills;
      ++c.in_checkpoint;
    } else {
      EXPECT_EQ(status, 128 + SIGKILL) << "start " << i;
      ++c.kills;
      if (early && no_file_yet && run_files(dir).empty()) ++c.in_packing;
      else ++c.in_loop;
    }
    wait_until_unlocked(dir);
    // SPHSHEAR_KILL_DEBUG=1: a line per start with each run's status, its checkpoint steps, and the first step
    // at which its time series differs from the uninterrupted run's (to find the start that broke a run).
    if (std::getenv("SPHSHEAR_KILL_DEBUG")) {
      std::printf("start %d status %d:", i, status);
      for (const fs::path& f : run_files(dir)) {
        std::printf(" %s [%s]", f.filename().c_str(), sph::read_status(f.string()).rfind("failed: cannot", 0) == 0 ? sph::read_status(f.string()).c_str() : sph::read_status(f.string()).substr(0, 20).c_str());
        for (const sph::CheckpointRecord& r : sph::read_checkpoints(f.string(), n_particles))
          std::printf(" %lld", static_cast<long long>(r.state.step));
        std::string rel = f.string();
        rel.replace(rel.find("-cut/"), 5, "-ref/");
        const auto a = sph::read_timeseries(f.string()), b = sph::read_timeseries(rel);
        for (std::size_t q = 0; q < a.size() && q < b.size(); ++q)
          if (a[q].stress_potential != b[q].stress_potential) {
            std::printf(" DIVERGED at step %lld", static_cast<long long>(a[q].step));
            break;
          }
      }
      std::printf("\n");
    }
    check_survivors(dir, complete, n_particles);
    if (::testing::Test::HasFatalFailure()) return c;
  }
  EXPECT_EQ(run_to_end(dir, args), 0);
  check_survivors(dir, complete, n_particles);
  return c;
}

void report(const KillCounts& c, const char* what) {
  std::printf("[kill] %s: %d SIGKILLs (%d in packing, %d in the time loop, %d in a checkpoint write), %d starts "
              "ended before their kill\n",
              what, c.kills, c.in_packing, c.in_loop, c.in_checkpoint, c.finished_first);
  EXPECT_GE(c.kills, 20) << what;
  EXPECT_GE(c.in_packing, 1) << what;
  EXPECT_GE(c.in_checkpoint, 2) << what;
}

TEST(Kill, RunSurvivesSigkillAtTwentyMomentsAndEndsWithTheSameBits) {
  const fs::path ref = sph::test::fresh_dir("kill", "run-ref"), cut = sph::test::fresh_dir("kill", "run-cut");
  write_case(ref / "c.toml", "r.h5", 1000.0);
  write_case(cut / "c.toml", "r.h5", 1000.0);
  const std::vector<std::string> args = {"run", "c.toml", "--resume", "--progress", "none", "--kokkos-threads=2"};
  ASSERT_EQ(run_to_end(ref, args), 0);
  const KillCounts c = kill_again_and_again(cut, args, 216);
  report(c, "run");
  expect_same(ref / "r.h5", cut / "r.h5");
}

TEST(Kill, EnsembleSurvivesSigkillAtTwentyMomentsAndEndsWithTheSameBits) {
  const fs::path ref = sph::test::fresh_dir("kill", "ensemble-ref"), cut = sph::test::fresh_dir("kill", "ensemble-cut");
  for (const fs::path& d : {ref, cut}) {
    write_case(d / "a.toml", "a.h5", 1000.0);
    write_case(d / "b.toml", "b.h5", 2000.0);  // half the steps: it finishes first
  }
  const std::vector<std::string> args = {"ensemble", "a.toml", "b.toml", "--resume", "--progress", "none",
                                         "--kokkos-threads=2"};
  ASSERT_EQ(run_to_end(ref, args), 0);
  const KillCounts c = kill_again_and_again(cut, args, 216);
  report(c, "ensemble");
  for (const char* f : {"a.h5", "b.h5"}) expect_same(ref / f, cut / f);
}

TEST(Kill, SweepSurvivesSigkillAtTwentyMomentsAndEndsWithTheSameBits) {
  const fs::path ref = sph::test::fresh_dir("kill", "sweep-ref"), cut = sph::test::fresh_dir("kill", "sweep-cut");
  for (const fs::path& d : {ref, cut})
    std::ofstream(d / "s.toml") << "[sweep]\nname='kill'\noutput_dir='out'\nseeds=2\ndefault_tier='test'\n"
                                   "[grid]\nspacing=[1e-4]\nshear_rate=[1000.0]\neta0=[0.1]\nB=[400.0]\n"
                                   "[tiers]\ntest=0\n[base.particles]\nn_per_side=6\n[base.shear]\ntotal_strain="
                                   SPHSHEAR_KILL_STRAIN "\n"
                                   "[base.output]\nsample_every=2\nsnapshot_every=3000\nstructure_every=1000\n"
                                   "checkpoint_every=150\n";
  const std::vector<std::string> args = {"sweep", "s.toml", "--progress", "none", "--threads-per-run", "2"};
  ASSERT_EQ(run_to_end(ref, args), 0);
  const KillCounts c = kill_again_and_again(cut, args, 216);
  report(c, "sweep");
  for (const fs::path& f : run_files(ref / "out")) expect_same(f, cut / "out" / "runs" / f.filename());
  EXPECT_EQ(run_files(cut / "out").size(), 2u);
}

}  // namespace
