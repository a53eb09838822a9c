// Checkpoints and resume: a member put back into a state taken from the engine continues with the same bits
// as the uninterrupted run (its lists made again from the recorded positions), whatever the moment of the
// state (just after a rebuild, after a filter, between them), with full and half lists and row blocks; and a
// run or an ensemble stopped by a signal and continued with --resume ends with the same run file contents
// (time series, structure, snapshots, results) as the run that was not stopped.
#include <cmath>
#include <csignal>
#include <cstdlib>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include "backends.hpp"
#include "test_util.hpp"
#include "engine/checkpoint.hpp"
#include "io/config.hpp"
#include "engine/ensemble.hpp"
#include "engine/run.hpp"
#include "io/run_file.hpp"
#include "engine/simulation.hpp"

namespace {

template <class E>
class Checkpoint : public ::testing::Test {};
TYPED_TEST_SUITE(Checkpoint, sph::test::Backends, sph::test::BackendName);

// Two members under strong shear (lists rebuilt and filtered every few steps), from perturbed lattices.
using sph::test::sheared_members;
using sph::test::start_perturbed;

template <class Engine>
bool order_moved(const Engine& e, int k) {
  const std::vector<int> order = e.particle_order(k);
  for (int i = 0; i < static_cast<int>(order.size()); ++i)
    if (order[i] != i) return true;
  return false;
}

// Runs `steps` steps without a stop, and again with a stop after each step in `stops`: a new engine put back
// into the state taken there. Every field of every member must come out equal, bit for bit.
template <class Engine>
void expect_resume_bitwise(const std::string& pair_list, int steps, const std::vector<int>& stops,
                           const std::string& reorder = "never") {
  const std::vector<sph::Config> configs = sheared_members(2, pair_list, reorder);
  Engine whole(configs);
  start_perturbed(whole, 30);
  for (int s = 0; s < steps; ++s) whole.step();
  for (int k = 0; k < 2; ++k) {
    ASSERT_GT(whole.list_builds(k), 3) << "the case must rebuild its lists";
    ASSERT_GT(whole.pair_list_filters(k), whole.list_builds(k)) << "and filter them between the builds";
    // With run.reorder = "cells" the particles must have moved in memory (at the 10th build and after).
    if (whole.reorders(k)) {
      ASSERT_GT(whole.list_builds(k), 2 * sph::kReorderBuilds) << "the case must reorder twice";
      EXPECT_TRUE(order_moved(whole, k));
    }
  }

  auto engine = std::make_unique<Engine>(configs);
  start_perturbed(*engine, 30);
  int done = 0;
  for (int stop : stops) {
    for (; done < stop; ++done) engine->step();
    std::vector<sph::MemberState> states;
    for (int k = 0; k < 2; ++k) states.push_back(engine->member_state(k));
    engine = std::make_unique<Engine>(configs);
    // A fresh engine: lattice, prepared, then the states.
    engine->prepare();
    for (int k = 0; k < 2; ++k) engine->restore_member_state(k, states[k]);
  }
  for (; done < steps; ++done) engine->step();
  for (int k = 0; k < 2; ++k) {
    SCOPED_TRACE(k);
    EXPECT_EQ(engine->step_count(k), whole.step_count(k));
    EXPECT_EQ(engine->positions(k), whole.positions(k));
    EXPECT_EQ(engine->velocities(k), whole.velocities(k));
    EXPECT_EQ(engine->accelerations(k), whole.accelerations(k));
    EXPECT_EQ(engine->densities(k), whole.densities(k));
    EXPECT_EQ(engine->list_builds(k), whole.list_builds(k));
    EXPECT_EQ(engine->pair_list_filters(k), whole.pair_list_filters(k));
    const sph::StateSums a = engine->sums(k), b = whole.sums(k);
    for (int q = 0; q < 9; ++q) {
      EXPECT_EQ(a.potential.t[q], b.potential.t[q]);
      EXPECT_EQ(a.dissipative.t[q], b.dissipative.t[q]);
      EXPECT_EQ(a.kinetic.t[q], b.kinetic.t[q]);
    }
  }
}

// Stops at every step of the first 12 (each moment of the rebuild and filter cycle), then a few later ones.
std::vector<int> stop_steps() {
  std::vector<int> out;
  for (int s = 1; s <= 12; ++s) out.push_back(s);
  for (int s : {20, 33, 47, 61, 90, 137, 180, 222, 251}) out.push_back(s);
  return out;
}

TYPED_TEST(Checkpoint, ResumedMembersContinueBitwiseHalfList) {
  expect_resume_bitwise<sph::Ensemble<TypeParam>>("half", 300, stop_steps());
}
TYPED_TEST(Checkpoint, ResumedMembersContinueBitwiseFullList) {
  expect_resume_bitwise<sph::Ensemble<TypeParam>>("full", 300, stop_steps());
}
// Particles reordered by cells (run.reorder): the state carries their order in memory.
// 1000 steps: about 23 builds, so two reorderings (at the 10th and 20th build), with stops between them.
std::vector<int> long_stop_steps() {
  std::vector<int> out = stop_steps();
  for (int s : {333, 420, 505, 611, 707, 802, 919}) out.push_back(s);
  return out;
}
TYPED_TEST(Checkpoint, ResumedMembersContinueBitwiseReordered) {
  expect_resume_bitwise<sph::Ensemble<TypeParam>>("half", 1000, long_stop_steps(), "cells");
}

#ifdef SPHSHEAR_HAS_DEVICE_EMULATION
// The device paths (full lists, the devices' layout: src/engine/device_emulation.hpp), on the host.
TEST(CheckpointDevicePaths, ResumedMembersContinueBitwise) {
  // run.reorder = "auto" reorders on a device: the order in memory carries over too.
  expect_resume_bitwise<sph::Ensemble<Kokkos::Serial, sph::EmulatedDeviceSpace>>("auto", 1000, long_stop_steps(),
                                                                                  "auto");
}
#endif

// The control: the same stops with only the positions and velocities carried over (lists and accelerations
// made new by prepare(), as a restart from a snapshot would) do not give the same bits, so the test above
// can tell.
TYPED_TEST(Checkpoint, PositionsAndVelocitiesAloneDoNotContinueBitwise) {
  const std::vector<sph::Config> configs = sheared_members(2, "auto");
  sph::Ensemble<TypeParam> whole(configs), cut(configs);
  start_perturbed(whole, 30);
  start_perturbed(cut, 30);
  for (int s = 0; s < 40; ++s) {
    whole.step();
    cut.step();
  }
  sph::Ensemble<TypeParam> again(configs);
  for (int k = 0; k < 2; ++k) {
    again.set_state(k, cut.positions(k), cut.velocities(k));
    again.set_step(k, cut.step_count(k));
  }
  again.prepare();
  for (int s = 0; s < 100; ++s) {
    whole.step();
    again.step();
  }
  EXPECT_NE(again.positions(0), whole.positions(0));
  EXPECT_NE(again.velocities(1), whole.velocities(1));
}

TYPED_TEST(Checkpoint, StateOfAnotherCaseIsRefused) {
  const std::vector<sph::Config> configs = sheared_members(2, "auto");
  sph::Ensemble<TypeParam> ens(configs);
  start_perturbed(ens, 30);
  ens.step();
  sph::MemberState s = ens.member_state(0);
  EXPECT_THROW(ens.restore_member_state(1, s), std::invalid_argument);  // another time step
  s = ens.member_state(0);
  s.x.pop_back();
  EXPECT_THROW(ens.restore_member_state(0, s), std::invalid_argument);
  s = ens.member_state(0);
  s.build_step = s.step + 1;
  EXPECT_THROW(ens.restore_member_state(0, s), std::invalid_argument);
}

// ---- Runs and their files ----------------------------------------------------------------------------

// 216 particles to strain 8 (1600 steps), every output kind on, checkpoints only when asked.
sph::Config small_run(const std::string& file, double shear_rate = 1000.0) {
  sph::Config c = sph::default_config();
  c.particles.n_per_side = 6;
  c.shear.shear_rate = shear_rate;
  c.shear.total_strain = 8.0;
  c.output.sample_every = 2;
  c.output.snapshot_every = 400;
  c.output.structure_every = 100;
  c.output.checkpoint_every = 0;
  c.output.checkpoint_seconds = 0.0;
  c.output.file = sph::test::temp_file(file, "checkpoint");
  return c;
}

sph::RunOptions quiet_options() {
  sph::RunOptions o;
  o.progress = sph::ProgressMode::None;
  return o;
}

// Every number of two run files' /timeseries, /structure, snapshots and /results, equal bit for bit (NaN
// equal to NaN).
void expect_same_run_file(const std::string& a, const std::string& b) {
  auto same = [](double x, double y) { return x == y || (std::isnan(x) && std::isnan(y)); };
  const std::vector<sph::Sample> sa = sph::read_timeseries(a), sb = sph::read_timeseries(b);
  ASSERT_EQ(sa.size(), sb.size());
  for (std::size_t i = 0; i < sa.size(); ++i) {
    ASSERT_EQ(sa[i].step, sb[i].step) << i;
    for (int q = 0; q < 9; ++q) {
      ASSERT_EQ(sa[i].stress_kinetic[q], sb[i].stress_kinetic[q]) << i;
      ASSERT_EQ(sa[i].stress_potential[q], sb[i].stress_potential[q]) << i;
      ASSERT_EQ(sa[i].stress_dissipative[q], sb[i].stress_dissipative[q]) << i;
    }
    ASSERT_EQ(sa[i].density_mean, sb[i].density_mean) << i;
    ASSERT_EQ(sa[i].kinetic_energy_peculiar, sb[i].kinetic_energy_peculiar) << i;
  }
  const sph::StructureSeries ta = sph::read_structure(a), tb = sph::read_structure(b);
  EXPECT_EQ(ta.step, tb.step);
  EXPECT_EQ(ta.layer_order, tb.layer_order);
  EXPECT_EQ(ta.g_r, tb.g_r);
  const std::vector<std::int64_t> steps = sph::read_snapshot_steps(a);
  EXPECT_EQ(steps, sph::read_snapshot_steps(b));
  for (std::int64_t step : steps) {
    const sph::Snapshot pa = sph::read_snapshot(a, step), pb = sph::read_snapshot(b, step);
    EXPECT_EQ(pa.position, pb.position) << step;
    EXPECT_EQ(pa.velocity, pb.velocity) << step;
    EXPECT_EQ(pa.acceleration, pb.acceleration) << step;
  }
  const sph::Results ra = sph::read_results(a), rb = sph::read_results(b);
  for (auto m : {&sph::Results::S_kin, &sph::Results::S_pot, &sph::Results::S_diss, &sph::Results::P_tot,
                 &sph::Results::I}) {
    EXPECT_EQ((ra.*m).value, (rb.*m).value);
    EXPECT_EQ((ra.*m).stderr_, (rb.*m).stderr_);
    EXPECT_TRUE(same((ra.*m).drift, (rb.*m).drift));
  }
  EXPECT_EQ(ra.n_samples_averaged, rb.n_samples_averaged);
  EXPECT_TRUE(same(ra.layer_order, rb.layer_order));
  EXPECT_EQ(ra.n_structure_averaged, rb.n_structure_averaged);
}

int interrupted_exit_code(const std::vector<sph::Config>& configs, sph::RunOptions options) {
  const std::vector<sph::MemberOutcome> out = sph::run_ensemble_default(configs, options);
  for (const sph::MemberOutcome& o : out)
    if (!o.ok) return o.exit_code;
  return 0;
}

TEST(RunResume, InterruptedRunContinuesToTheSameFile) {
  const sph::Config ref = small_run("whole.h5");
  sph::run_case_default(ref, quiet_options());
  sph::Config c = small_run("cut.h5");
  c.output.checkpoint_every = 300;  // the signal comes between two of them
  sph::RunOptions stop = quiet_options();
  stop.raise_sigint_at_step = 777;
  EXPECT_EQ(interrupted_exit_code({c}, stop), 130);
  EXPECT_EQ(sph::read_status(c.output.file).rfind("failed: interrupted", 0), 0u);
  ASSERT_TRUE(std::filesystem::exists(sph::checkpoint_path(c.output.file)));
  EXPECT_EQ(sph::read_checkpoint(sph::checkpoint_path(c.output.file), 216).state.step, 777);
  EXPECT_EQ(sph::read_checkpoint(c.output.file + ".checkpoint.prev", 216).state.step, 600);
  sph::RunOptions resume = quiet_options();
  resume.resume = true;
  const sph::RunSummary r = sph::run_case_default(c, resume);
  EXPECT_EQ(r.resumed_from_step, 777);
  EXPECT_EQ(sph::read_status(c.output.file), "complete");
  EXPECT_FALSE(std::filesystem::exists(sph::checkpoint_path(c.output.file)));  // removed once complete
  EXPECT_TRUE(sph::validate_run_file(c.output.file, true).empty());
  expect_same_run_file(ref.output.file, c.output.file);
  // Resumed again: complete, nothing runs.
  const sph::RunSummary again = sph::run_case_default(c, resume);
  EXPECT_TRUE(again.already_complete);
  EXPECT_EQ(again.results.S_diss.value, r.results.S_diss.value);
}

TEST(RunResume, RunsWrittenAfterTheCheckpointAreCutBack) {
  // A run stopped at step 777 whose newest checkpoint is gone (as if killed before writing it) continues from
  // step 600: the samples, structure rows and snapshot written after 600 are dropped and written again.
  const sph::Config ref = small_run("whole2.h5");
  sph::run_case_default(ref, quiet_options());
  sph::Config c = small_run("cut2.h5");
  c.output.checkpoint_every = 300;
  sph::RunOptions stop = quiet_options();
  stop.raise_sigint_at_step = 777;
  EXPECT_EQ(interrupted_exit_code({c}, stop), 130);
  std::filesystem::rename(c.output.file + ".checkpoint.prev", sph::checkpoint_path(c.output.file));
  EXPECT_EQ(sph::read_snapshot_steps(c.output.file).back(), 400);  // (snapshot_every 400)
  sph::RunOptions resume = quiet_options();
  resume.resume = true;
  EXPECT_EQ(sph::run_case_default(c, resume).resumed_from_step, 600);
  expect_same_run_file(ref.output.file, c.output.file);
}

// Two members of different lengths (1600 and 800 steps): run whole into <name>0-whole.h5 and <name>1-whole.h5,
// and again into <name>0-cut.h5 and <name>1-cut.h5 with a checkpoint every 300 steps, stopped by SIGINT at step
// 350 (checkpoints at 300 and 350 for both).
struct StoppedPair {
  std::vector<sph::Config> whole, cut;
};
StoppedPair stopped_pair(const std::string& name) {
  StoppedPair p;
  p.whole = {small_run(name + "0-whole.h5"), small_run(name + "1-whole.h5", 2000.0)};
  EXPECT_EQ(interrupted_exit_code(p.whole, quiet_options()), 0);
  p.cut = {small_run(name + "0-cut.h5"), small_run(name + "1-cut.h5", 2000.0)};
  for (auto& x : p.cut) x.output.checkpoint_every = 300;
  sph::RunOptions stop = quiet_options();
  stop.raise_sigint_at_step = 350;
  EXPECT_EQ(interrupted_exit_code(p.cut, stop), 130);
  return p;
}

// Resumes the stopped pair: both members must continue from `step` (-1: start again) and end as the whole run.
void expect_resumed_as_whole(const StoppedPair& p, std::int64_t step) {
  sph::RunOptions resume = quiet_options();
  resume.resume = true;
  const std::vector<sph::MemberOutcome> out = sph::run_ensemble_default(p.cut, resume);
  for (int k = 0; k < 2; ++k) {
    SCOPED_TRACE(k);
    ASSERT_TRUE(out[k].ok) << out[k].error;
    EXPECT_EQ(out[k].summary.resumed_from_step, step);
    expect_same_run_file(p.whole[k].output.file, p.cut[k].output.file);
  }
}

TEST(RunResume, EnsembleMembersKilledBetweenTheirCheckpointsContinueTogether) {
  // Member 1's newest checkpoint is removed, as if the process died between the two members' writes: both
  // continue from 300.
  const StoppedPair p = stopped_pair("e");
  const std::string& file = p.cut[1].output.file;
  std::filesystem::rename(file + ".checkpoint.prev", sph::checkpoint_path(file));
  expect_resumed_as_whole(p, 300);
}

TEST(RunResume, AMemberWithoutACheckpointStartsTheEnsembleAgain) {
  // Member 1 killed before its first checkpoint (both its checkpoints removed), member 0 with checkpoints at
  // 300 and 350: both start again from step 0, and both files end as those of the ensemble never stopped.
  const StoppedPair p = stopped_pair("f");
  ASSERT_EQ(sph::read_checkpoints(p.cut[0].output.file, 216).size(), 2u);
  std::filesystem::remove(sph::checkpoint_path(p.cut[1].output.file));
  std::filesystem::remove(p.cut[1].output.file + ".checkpoint.prev");
  expect_resumed_as_whole(p, -1);
}

TEST(RunResume, AMemberWithoutARunFileJoinsTheMembersThatContinue) {
  // Member 0 stopped at step 350 (checkpoint at 300 and 350), then resumed beside a new member 1, which starts
  // at step 0 while member 0 continues. Member 1's start (its first snapshot, taken after member 0 was put back)
  // must be that of an ensemble started together, bit for bit, and finite: the restore of member 0 allocates
  // the kept pair geometry, whose rows of member 1 are not filled until its first step.
  std::vector<sph::Config> ref = {small_run("j0-whole.h5"), small_run("j1-whole.h5", 2000.0)};
  ASSERT_EQ(interrupted_exit_code(ref, quiet_options()), 0);
  std::vector<sph::Config> c = {small_run("j0-cut.h5"), small_run("j1-cut.h5", 2000.0)};
  c[0].output.checkpoint_every = 300;
  sph::RunOptions stop = quiet_options();
  stop.raise_sigint_at_step = 350;
  EXPECT_EQ(interrupted_exit_code({c[0]}, stop), 130);
  sph::RunOptions resume = quiet_options();
  resume.resume = true;
  const std::vector<sph::MemberOutcome> out = sph::run_ensemble_default(c, resume);
  ASSERT_TRUE(out[0].ok) << out[0].error;
  ASSERT_TRUE(out[1].ok) << out[1].error;
  EXPECT_EQ(out[0].summary.resumed_from_step, 350);
  EXPECT_EQ(out[1].summary.resumed_from_step, -1);
  for (const sph::Config& x : c) {
    const std::vector<std::string> problems = sph::validate_run_file(x.output.file, true);
    EXPECT_TRUE(problems.empty()) << x.output.file << ": " << problems.front();
  }
  const sph::Snapshot a = sph::read_snapshot(ref[1].output.file, 0), b = sph::read_snapshot(c[1].output.file, 0);
  EXPECT_EQ(a.position, b.position);
  EXPECT_EQ(a.velocity, b.velocity);
  EXPECT_EQ(a.acceleration, b.acceleration);
  EXPECT_EQ(a.density, b.density);
  EXPECT_EQ(a.pressure, b.pressure);
}

TEST(RunResume, ResumeRefusesAnotherInputAndStartsWithoutAFile) {
  sph::Config c = small_run("refuse.h5");
  c.output.checkpoint_every = 500;
  sph::RunOptions stop = quiet_options();
  stop.raise_sigint_at_step = 120;
  EXPECT_EQ(interrupted_exit_code({c}, stop), 130);
  sph::RunOptions resume = quiet_options();
  resume.resume = true;
  sph::Config other = c;
  other.packing.seed = 7;
  try {
    sph::run_case_default(other, resume);
    FAIL() << "a run of another input was resumed";
  } catch (const sph::RunError& e) {
    EXPECT_EQ(e.exit_code, 5);
    EXPECT_NE(std::string(e.what()).find("packing.seed = 1 in the file, packing.seed = 7 here"), std::string::npos)
        << e.what();
  }
  EXPECT_EQ(sph::read_status(c.output.file).rfind("failed: interrupted", 0), 0u);  // untouched
  // Keys that do not change the run may differ.
  sph::Config same = c;
  same.output.checkpoint_every = 100;
  same.run.step_limit = 5000000;
  EXPECT_EQ(sph::run_case_default(same, resume).resumed_from_step, 120);
  // No file: --resume starts the run.
  sph::Config fresh = small_run("fresh.h5");
  EXPECT_EQ(sph::run_case_default(fresh, resume).resumed_from_step, -1);
  EXPECT_EQ(sph::read_status(fresh.output.file), "complete");
}

}  // namespace

namespace {

sph::CheckpointRecord record_of_step(std::int64_t step) {
  sph::CheckpointRecord c;
  c.input_toml = "# a run";
  c.run_created_utc = "2026-01-01T00:00:00Z";
  c.code_version = "test";
  c.execution_space = "Serial";
  c.written_utc = "now";
  c.state.step = c.state.build_step = c.state.filter_step = step;
  c.state.dt = 1e-6;
  for (std::vector<double>* v : {&c.state.x, &c.state.v, &c.state.a, &c.state.x_ref, &c.state.x_filter})
    v->assign(3 * 8, 0.5 * static_cast<double>(step));
  return c;
}

std::vector<std::int64_t> steps_on_disk(const std::string& run) {
  std::vector<std::int64_t> out;
  for (const sph::CheckpointRecord& c : sph::read_checkpoints(run, 8)) out.push_back(c.state.step);
  return out;
}

}  // namespace

// A process killed after writing its `.new` whole but before the renames leaves the newest checkpoint there;
// the next write puts it in place before it writes its own, so a kill during that write cannot lose it (the
// two generations then hold it and the one before).
TEST(CheckpointFiles, AWholeNewFileLeftByAKillIsKeptByTheNextWrite) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / "sphshear-tests" / "checkpoint-new";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string run = (dir / "r.h5").string(), other = (dir / "o.h5").string();
  sph::write_checkpoint(run, record_of_step(10));
  sph::write_checkpoint(run, record_of_step(20));
  // Step 30 written whole as .new, never renamed (a kill between the fsync and the renames).
  sph::write_checkpoint(other, record_of_step(30));
  fs::copy_file(other + ".checkpoint", run + ".checkpoint.new");
  ASSERT_EQ(steps_on_disk(run), (std::vector<std::int64_t>{30, 20, 10}));
  // The next write is killed halfway, in a process of its own (the helper below, whose first write it is):
  // step 30 must survive it.
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    setenv("SPHSHEAR_TEST_KILL_IN_CHECKPOINT", "1", 1);
    setenv("SPHSHEAR_TEST_CHECKPOINT_RUN", run.c_str(), 1);
    // The helper runs alone, whatever shard of the suite this process is.
    unsetenv("GTEST_TOTAL_SHARDS");
    unsetenv("GTEST_SHARD_INDEX");
    unsetenv("GTEST_SHARD_STATUS_FILE");
    execl("/proc/self/exe", "sphshear_tests", "--gtest_filter=CheckpointFiles.WriteStep40Helper", nullptr);
    _exit(127);
  }
  int status = 0;
  ASSERT_EQ(waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL)
      << "the write was to be killed halfway; the helper "
      << (WIFEXITED(status) ? "exited with " + std::to_string(WEXITSTATUS(status)) : std::string("died otherwise"));
  EXPECT_EQ(steps_on_disk(run), (std::vector<std::int64_t>{30, 20}));
  // A write that completes keeps 40 and 30.
  sph::write_checkpoint(run, record_of_step(40));
  EXPECT_EQ(steps_on_disk(run), (std::vector<std::int64_t>{40, 30}));
}

// The helper of the test above: with SPHSHEAR_TEST_CHECKPOINT_RUN set, writes the checkpoint of step 40 of that
// run (and, with SPHSHEAR_TEST_KILL_IN_CHECKPOINT = 1, dies in it); otherwise it does nothing.
TEST(CheckpointFiles, WriteStep40Helper) {
  const char* run = std::getenv("SPHSHEAR_TEST_CHECKPOINT_RUN");
  if (!run) return;
  sph::write_checkpoint(run, record_of_step(40));
}
