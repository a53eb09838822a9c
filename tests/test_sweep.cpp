// Sweeps: the paper's Table 1 grid (72 combinations in 27 classes, the tiers), input errors, the environment
// of the children (and the program's own short spin-waits), a small sweep with a similarity check that is
// interrupted and resumed, and the smoke tier of the paper's sweep.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <thread>
#include <type_traits>

#include <Kokkos_Core.hpp>
#include <gtest/gtest.h>

#include "io/h5io.hpp"
#include "engine/openmp_wait.hpp"
#include "io/run_file.hpp"
#include "sphshear_config.hpp"
#include "study/sweep.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;

namespace {

const std::string kSource = SPHSHEAR_SOURCE_DIR;
const std::string kExe = std::string(SPHSHEAR_BINARY_DIR) + "/sphshear";

TEST(Sweep, PaperTable1GridClassesAndTiers) {
  const sph::SweepSpec spec = sph::load_sweep_spec(kSource + "/inputs/paper-table1.toml");
  const std::map<std::string, std::size_t> expected = {{"smoke", 3}, {"ci-short", 7}, {"ci", 10}, {"full", 16}, {"complete", 27}};
  for (const auto& [tier, n_classes] : expected) {
    const sph::SweepPlan plan = sph::plan_sweep(spec, tier);
    EXPECT_EQ(plan.grid_size, 108);
    EXPECT_EQ(plan.members.size(), 72u);
    EXPECT_EQ(plan.classes.size(), 27u);
    EXPECT_EQ(plan.selected.size(), n_classes) << tier;
  }
  const sph::SweepPlan plan = sph::plan_sweep(spec, "complete");
  std::size_t members = 0;
  for (const sph::SweepClass& c : plan.classes) {
    members += c.members.size();
    for (int k : c.members) {
      const sph::SweepMember& m = plan.members[k];
      EXPECT_LE(m.Re_system, 10.0 * (1 + 1e-12));
      EXPECT_NEAR(m.Re / c.Re, 1.0, 1e-9);
      EXPECT_NEAR(m.Ma / c.Ma, 1.0, 1e-9);
      EXPECT_EQ(m.n_steps, c.n_steps);
      // n_steps = ceil(max(200/Ma, 1000/Re)) for strain 50 at h = s (up to the round-off guard of derive).
      const double expect = std::ceil(std::max(200.0 / m.Ma, 1000.0 / m.Re));
      EXPECT_LE(std::fabs(static_cast<double>(m.n_steps) - expect), 1.0) << m.index;
    }
  }
  EXPECT_EQ(members, 72u);
  // The cheapest class is the embedded default case.
  EXPECT_EQ(plan.classes[0].n_steps, 10000);
  EXPECT_NEAR(plan.classes[0].Re, 0.1, 1e-12);
}

TEST(Sweep, InputErrorsNameTheKey) {
  const std::string grid = "[grid]\nspacing=[1e-4]\nshear_rate=[1000.0]\neta0=[0.1]\nB=[400.0]\n";
  auto message = [](const std::string& text) {
    try {
      sph::parse_sweep_spec(text, "test.toml", ".");
    } catch (const sph::ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message(grid + "[sweep]\nnmae='x'\n").find("sweep.nmae"), std::string::npos);
  EXPECT_NE(message("[grid]\nspacing=[1e-4]\n").find("grid.shear_rate"), std::string::npos);
  EXPECT_NE(message(grid + "[base.fluid]\netta0=1.0\n").find("fluid.etta0"), std::string::npos);
  EXPECT_NE(message("[grid]\nspacing=[-1.0]\nshear_rate=[1.0]\neta0=[0.1]\nB=[400.0]\n").find("grid.spacing"),
            std::string::npos);
  const sph::SweepSpec spec = sph::parse_sweep_spec(grid, "test.toml", ".");
  try {
    sph::plan_sweep(spec, "nonsense");
    FAIL();
  } catch (const sph::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("nonsense"), std::string::npos);
  }
}

// What a child run's execution_space attribute says for `threads` Kokkos threads ("OpenMP (2 threads)"): a
// child runs on the build's backend (SPHSHEAR_BACKEND, not Kokkos's default space: the serial and asan
// presets build against a Kokkos with OpenMP too). OpenMP takes the threads, Serial has one; empty (not
// checked) for device backends.
std::string expected_threads(const int threads) {
#if defined(SPHSHEAR_BACKEND_SERIAL)
  (void)threads;
  return "(1 thread)";
#elif defined(SPHSHEAR_BACKEND_OPENMP)
  return "(" + std::to_string(threads) + (threads == 1 ? " thread)" : " threads)");
#else
  (void)threads;
  return "";
#endif
}

using sph::test::small_sweep;

// The sweep's children: unpinned threads, and short spin-waits unless the user chose how threads wait.
TEST(Sweep, ChildrenGetShortSpinWaitsUnlessTheUserChose) {
  using sph::test::ScopedEnv;
  auto count = [](const std::vector<std::string>& env, const std::string& prefix) {
    return std::count_if(env.begin(), env.end(), [&](const std::string& e) { return e.rfind(prefix, 0) == 0; });
  };
  auto has = [](const std::vector<std::string>& env, const std::string& entry) {
    return std::find(env.begin(), env.end(), entry) != env.end();
  };
  {
    ScopedEnv policy("OMP_WAIT_POLICY", nullptr), spin("GOMP_SPINCOUNT", nullptr), bind("OMP_PROC_BIND", "spread");
#if defined(KOKKOS_ENABLE_OPENMP) && defined(__GNUC__) && !defined(__clang__)
    EXPECT_TRUE(sph::short_spin_waits_apply());  // GCC's libgomp, nothing chosen
#endif
    const auto env = sph::child_environment();
    const bool libgomp = sph::short_spin_waits_apply();
    EXPECT_EQ(has(env, "GOMP_SPINCOUNT=1000"), libgomp);
    EXPECT_EQ(count(env, "GOMP_SPINCOUNT="), libgomp ? 1 : 0);
    EXPECT_TRUE(has(env, "OMP_PROC_BIND=false"));
    EXPECT_EQ(count(env, "OMP_PROC_BIND="), 1);
    EXPECT_EQ(count(env, "OMP_WAIT_POLICY="), 0);
  }
  {
    ScopedEnv policy("OMP_WAIT_POLICY", nullptr), spin("GOMP_SPINCOUNT", "50000");
    const auto env = sph::child_environment();
    EXPECT_TRUE(has(env, "GOMP_SPINCOUNT=50000"));
    EXPECT_EQ(count(env, "GOMP_SPINCOUNT="), 1);
  }
  {
    ScopedEnv policy("OMP_WAIT_POLICY", "active"), spin("GOMP_SPINCOUNT", nullptr);
    const auto env = sph::child_environment();
    EXPECT_TRUE(has(env, "OMP_WAIT_POLICY=active"));
    EXPECT_EQ(count(env, "GOMP_SPINCOUNT="), 0);
  }
  // And a child really gets it: a stand-in executable writes its environment and fails.
  const std::string dir = (fs::temp_directory_path() / "sphshear-tests" / "child-env").string();
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string fake = dir + "/fake-sphshear";
  std::ofstream(fake) << "#!/bin/sh\nenv > \"$(dirname \"$0\")/child.env\"\nexit 3\n";
  fs::permissions(fake, fs::perms::owner_all);
  ScopedEnv policy("OMP_WAIT_POLICY", nullptr), spin("GOMP_SPINCOUNT", nullptr);
  const sph::SweepSpec spec = sph::parse_sweep_spec(small_sweep(dir + "/sweep"), "small.toml", ".");
  sph::SweepOptions options;
  options.executable = fake;
  options.engine = "processes";
  options.jobs = 1;
  options.progress = sph::ProgressMode::None;
  std::ostringstream log;
  options.log = &log;
  const sph::SweepOutcome out = sph::run_sweep(spec, options);
  EXPECT_EQ(out.runs_done, 0);
  EXPECT_EQ(out.runs_failed, out.runs_total);
  EXPECT_NE(log.str().find("exit status 3"), std::string::npos) << log.str();
  std::ifstream in(dir + "/child.env");
  ASSERT_TRUE(in.good());
  std::vector<std::string> child;
  for (std::string line; std::getline(in, line);) child.push_back(line);
  EXPECT_EQ(has(child, "GOMP_SPINCOUNT=1000"), sph::short_spin_waits_apply());
  EXPECT_TRUE(has(child, "OMP_PROC_BIND=false"));
  // An executable that cannot be executed: each run fails with the reason.
  fs::permissions(fake, fs::perms::owner_read | fs::perms::owner_write);
  fs::remove_all(dir + "/sweep");
  std::ostringstream log2;
  options.log = &log2;
  const sph::SweepOutcome out2 = sph::run_sweep(spec, options);
  EXPECT_EQ(out2.runs_failed, out2.runs_total);
  EXPECT_NE(log2.str().find("exit status 127: sphshear sweep: cannot execute " + fake + ": Permission denied"),
            std::string::npos) << log2.str();
}

// The sphshear program itself: it executes itself again with short spin-waits when the environment does not
// choose, with its arguments (here --kokkos-threads=1) intact, and leaves the user's choice alone.
TEST(Sweep, ProgramRunsWithShortSpinWaitsUnlessTheEnvironmentChooses) {
  auto info = [](const std::string& env) {
    const std::string cmd = "env -u GOMP_SPINCOUNT -u OMP_WAIT_POLICY OMP_PROC_BIND=false " + env + " '" + kExe +
                            "' --kokkos-threads=1 info 2>&1";
    std::FILE* pipe = popen(cmd.c_str(), "r");
    std::string out;
    if (pipe == nullptr) return out;
    char buf[512];
    while (std::fgets(buf, sizeof buf, pipe)) out += buf;
    EXPECT_EQ(pclose(pipe), 0) << out;
    return out;
  };
  bool libgomp = false;
  {
    sph::test::ScopedEnv policy("OMP_WAIT_POLICY", nullptr), spin("GOMP_SPINCOUNT", nullptr);
    libgomp = sph::short_spin_waits_apply();
  }
  const std::string plain = info("");
  EXPECT_NE(plain.find(libgomp ? "OpenMP threads wait:     GOMP_SPINCOUNT=1000\n"
                               : "OpenMP threads wait:     the OpenMP runtime's default\n"),
            std::string::npos) << plain;
  if (std::string(Kokkos::DefaultExecutionSpace::name()) == "OpenMP") {
    EXPECT_NE(plain.find("(concurrency 1)"), std::string::npos) << plain;
  }
  const std::string spin = info("GOMP_SPINCOUNT=50000");
  EXPECT_NE(spin.find("OpenMP threads wait:     GOMP_SPINCOUNT=50000\n"), std::string::npos) << spin;
  const std::string passive = info("OMP_WAIT_POLICY=passive");
  EXPECT_NE(passive.find("OpenMP threads wait:     OMP_WAIT_POLICY=passive\n"), std::string::npos) << passive;
}

TEST(Sweep, ProcessEngineGivesTheEnsembleEngineResults) {
  // The same small sweep through both engines: every run completes, and each run's results agree (the two
  // engines step the same kernels; only the stress reductions may differ in their last bits).
  std::map<std::string, std::vector<double>> by_engine;
  for (const std::string engine : {"processes", "ensemble"}) {
    const std::string dir = (fs::temp_directory_path() / "sphshear-tests" / ("engine-" + engine)).string();
    fs::remove_all(dir);
    const sph::SweepSpec spec = sph::parse_sweep_spec(small_sweep(dir), "small.toml", ".");
    sph::SweepOptions options;
    options.executable = kExe;
    options.engine = engine;
    options.jobs = 2;
    if (engine == "ensemble") options.threads_per_run = 1;  // the ensemble's child on one thread, as asked
    options.progress = sph::ProgressMode::None;
    std::ostringstream log;
    options.log = &log;
    const sph::SweepOutcome out = sph::run_sweep(spec, options);
    ASSERT_EQ(out.runs_done, 4) << engine << "\n" << log.str();
    std::vector<std::string> files;
    for (const auto& e : fs::directory_iterator(dir + "/runs"))
      if (e.path().extension() == ".h5") files.push_back(e.path().string());
    std::sort(files.begin(), files.end());
    for (const std::string& f : files) {
      by_engine[engine].push_back(sph::read_results(f).S_diss.value);
      const std::string space = sph::h5::File::open(f).read_attribute_string("execution_space");
      EXPECT_NE(space.find(expected_threads(1)), std::string::npos) << engine << ": " << space;
    }
  }
  ASSERT_EQ(by_engine["processes"].size(), 4u);
  for (std::size_t k = 0; k < 4; ++k)
    EXPECT_NEAR(by_engine["processes"][k], by_engine["ensemble"][k], 1e-10 * std::fabs(by_engine["ensemble"][k]));
}

TEST(Sweep, ResumeKeepsCompleteRunsAndRedoesTheRest) {
  const std::string dir = (fs::temp_directory_path() / "sphshear-tests" / "small-sweep").string();
  fs::remove_all(dir);
  const sph::SweepSpec spec = sph::parse_sweep_spec(small_sweep(dir), "small.toml", ".");
  const sph::SweepPlan plan = sph::plan_sweep(spec, "");
  ASSERT_EQ(plan.members.size(), 6u);
  ASSERT_EQ(plan.selected.size(), 3u);
  ASSERT_EQ(plan.checks.size(), 1u);
  sph::SweepOptions options;
  options.executable = kExe;
  options.jobs = 2;
  options.progress = sph::ProgressMode::None;
  std::ostringstream log;
  options.log = &log;
  const sph::SweepOutcome first = sph::run_sweep(spec, options);
  ASSERT_EQ(first.runs_total, 4);
  ASSERT_EQ(first.runs_done, 4) << log.str();
  EXPECT_EQ(first.runs_reused, 0);
  // The similarity check ran (it differs from its representative only by round-off in its inputs).
  ASSERT_EQ(first.similarity_deviation.size(), 1u);
  EXPECT_LT(first.similarity_deviation[0].second, 3.0) << log.str();

  // Interrupted state: one run file missing, one left "running" (a run killed midway), two complete.
  std::vector<std::string> files;
  for (const auto& e : fs::directory_iterator(dir + "/runs"))
    if (e.path().extension() == ".h5") files.push_back(e.path().string());
  std::sort(files.begin(), files.end());
  ASSERT_EQ(files.size(), 4u);
  fs::remove(files[0]);
  {
    sph::h5::File f = sph::h5::File::open(files[1], true);
    f.write_attribute("status", std::string("running"));
  }
  const auto kept_time_2 = fs::last_write_time(files[2]), kept_time_3 = fs::last_write_time(files[3]);
  log.str("");
  const sph::SweepOutcome second = sph::run_sweep(spec, options);
  EXPECT_EQ(second.runs_reused, 2) << log.str();
  EXPECT_EQ(second.runs_done, 2);
  EXPECT_EQ(second.runs_failed, 0);
  EXPECT_EQ(fs::last_write_time(files[2]), kept_time_2);  // nothing recomputed that had finished
  EXPECT_EQ(fs::last_write_time(files[3]), kept_time_3);
  for (const std::string& f : files) EXPECT_TRUE(sph::validate_run_file(f, true).empty()) << f;
  // The ensemble engine's child took all cores (--threads-per-run not given).
  const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  for (const std::string& f : {files[0], files[1]}) {
    const std::string space = sph::h5::File::open(f).read_attribute_string("execution_space");
    EXPECT_NE(space.find(expected_threads(cores)), std::string::npos) << space;
  }

  // The sweep file: every selected class complete, members of a class share its normalised results.
  const sph::h5::File sweep = sph::h5::File::open(second.sweep_file);
  EXPECT_EQ(sweep.read_attribute_string("schema"), "sphshear-sweep/1");
  const auto status = sweep.open_dataset("classes/status").read_int64s();
  int complete = 0;
  for (auto s : status) complete += s == 2;
  EXPECT_EQ(complete, 3);
  const auto cls = sweep.open_dataset("members/class_id").read_int64s();
  const auto own = sweep.open_dataset("members/own_run").read_int64s();
  const auto sdiss = sweep.open_dataset("members/S_diss_over_Sigma_shear").read_doubles();
  const auto cdiss = sweep.open_dataset("classes/S_diss_over_Sigma_shear").read_doubles();
  for (std::size_t k = 0; k < cls.size(); ++k)
    if (status[cls[k]] == 2 && !own[k]) {
      EXPECT_EQ(sdiss[k], cdiss[cls[k]]);
    }
  // A third start has nothing left to do.
  const sph::SweepOutcome third = sph::run_sweep(spec, options);
  EXPECT_EQ(third.runs_reused, 4);
  EXPECT_EQ(third.runs_done, 0);
}

TEST(Sweep, PaperSmokeTier) {
  // The smoke tier of the paper's sweep: 3 classes with the file's 3 seeds each, 430 401 steps in all.
  sph::SweepSpec spec = sph::load_sweep_spec(kSource + "/inputs/paper-table1.toml");
  spec.output_dir = (fs::temp_directory_path() / "sphshear-tests" / "paper-smoke").string();
  fs::remove_all(spec.output_dir);
  sph::SweepOptions options;
  options.executable = kExe;
  options.tier = "smoke";
  options.jobs = 2;
  options.progress = sph::ProgressMode::Lines;
  std::ostringstream log;
  options.log = &log;
  const sph::SweepOutcome out = sph::run_sweep(spec, options);
  EXPECT_EQ(out.runs_total, 9);
  EXPECT_EQ(out.runs_done, 9) << log.str();
  const sph::h5::File sweep = sph::h5::File::open(out.sweep_file);
  const auto status = sweep.open_dataset("classes/status").read_int64s();
  const auto sdiss = sweep.open_dataset("classes/S_diss_over_Sigma_shear").read_doubles();
  const auto ptot = sweep.open_dataset("classes/P_tot_over_Sigma_stiff").read_doubles();
  const auto nseeds = sweep.open_dataset("classes/n_seeds").read_int64s();
  for (int c = 0; c < 3; ++c) {
    EXPECT_EQ(status[c], 2);
    EXPECT_EQ(nseeds[c], 3);
    EXPECT_NEAR(sdiss[c], 1.0, 0.15) << "class " << c;  // dissipative viscosity near eta0
    EXPECT_TRUE(std::isfinite(ptot[c]));
  }
  for (std::size_t c = 3; c < status.size(); ++c) EXPECT_EQ(status[c], 0);
  RecordProperty("wall_seconds", std::to_string(out.wall_seconds));
  std::cerr << log.str();
}

}  // namespace
