// The command line as a hostile or careless user meets it: Kokkos' options and warnings, outputs that exist,
// are held by another process or are the input itself, a second writer of one file, a bad output path found
// before packing, SIGTERM during packing, packing collapse, and cases outside the method's range.
#include <algorithm>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>

#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include "io/config.hpp"
#include "io/file_safety.hpp"
#include "io/h5io.hpp"
#include "io/run_file.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;

namespace {

const std::string kExe = std::string(SPHSHEAR_BINARY_DIR) + "/sphshear";

struct Outcome {
  int status = -1;  // exit status (128 + signal for a signal)
  std::string out, err;
};

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// Runs `args` (a shell command line after the executable) in `dir`, with `env` (assignments) before it.
Outcome sphshear(const fs::path& dir, const std::string& args, const std::string& env = "OMP_PROC_BIND=false") {
  const fs::path out = dir / "cmd.out", err = dir / "cmd.err";
  const std::string cmd = "cd '" + dir.string() + "' && env " + env + " '" + kExe + "' " + args + " >'" +
                          out.string() + "' 2>'" + err.string() + "'";
  const int raw = std::system(cmd.c_str());
  Outcome o;
  o.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : 128 + WTERMSIG(raw);
  o.out = slurp(out);
  o.err = slurp(err);
  return o;
}

// A short run from the perfect lattice (no packing): 2000 steps to strain 10, 100 samples in the window.
const std::string kQuick =
    "--kokkos-threads=1 --progress none --set packing.start=lattice --set packing.perturbation=0 "
    "--set shear.total_strain=10";

#define EXPECT_CONTAINS(text, part) EXPECT_NE(std::string(text).find(part), std::string::npos) << (text)

TEST(Cli, KokkosWarningsGoToStderrAndPrintConfigFeedsRun) {
  const fs::path dir = sph::test::fresh_dir("cli", "stdout");
  // Without OMP_PROC_BIND, Kokkos 3.4's OpenMP backend warns; stdout must stay the TOML alone.
  const Outcome o = sphshear(dir, "run --print-config", "-u OMP_PROC_BIND");
  ASSERT_EQ(o.status, 0) << o.err;
  EXPECT_EQ(o.out.find("WARNING"), std::string::npos) << o.out;
  EXPECT_EQ(o.out.rfind("# sphshear configuration", 0), 0u) << o.out;
  EXPECT_NO_THROW(sph::parse_config(o.out, "stdout"));
#ifdef KOKKOS_ENABLE_OPENMP
  EXPECT_CONTAINS(o.err, "OMP_PROC_BIND");
#endif
}

TEST(Cli, KokkosOptionsAreCheckedWithOneLineErrors) {
  const fs::path dir = sph::test::fresh_dir("cli", "kokkos-options");
  for (const char* bad : {"--kokkos-threads=0", "--kokkos-threads=abc", "--kokkos-threads=-5", "--kokkos-threads="}) {
    const Outcome o = sphshear(dir, std::string("info ") + bad);
    EXPECT_EQ(o.status, 2) << bad << ": " << o.err;
    EXPECT_CONTAINS(o.err, "--kokkos-threads");
    EXPECT_EQ(std::count(o.err.begin(), o.err.end(), '\n'), 1) << o.err;
  }
  const Outcome typo = sphshear(dir, "info --kokkos-thread=1");
  EXPECT_EQ(typo.status, 2);
  EXPECT_CONTAINS(typo.err, "unknown Kokkos option '--kokkos-thread'");
  const Outcome before = sphshear(dir, "--kokkos-threads=0 info");
  EXPECT_EQ(before.status, 2) << before.err;
  const Outcome good = sphshear(dir, "info --kokkos-threads=1");
  EXPECT_EQ(good.status, 0) << good.err;
  EXPECT_CONTAINS(good.out, "concurrency 1");
}

// An unknown command or option is named in one line with what there is; no command lists the commands.
TEST(Cli, UnknownCommandsAndOptionsAreNamedWithTheCommands) {
  const fs::path dir = sph::test::fresh_dir("cli", "unknown");
  const Outcome cmd = sphshear(dir, "frobnicate");
  EXPECT_EQ(cmd.status, 2);
  EXPECT_EQ(cmd.err, "sphshear: unknown command 'frobnicate'; the commands are: run, ensemble, sweep, analyze, "
                     "predict, calibrate, info, validate, structure, xdmf (sphshear --help)\n");
  const Outcome none = sphshear(dir, "");
  EXPECT_EQ(none.status, 2);
  EXPECT_CONTAINS(none.err, "sphshear: a command is required: run, ensemble,");
  const Outcome opt = sphshear(dir, "run --frob");
  EXPECT_EQ(opt.status, 2);
  EXPECT_EQ(opt.err, "sphshear run: unknown option '--frob' (sphshear run --help lists what it takes)\n");
  const Outcome top = sphshear(dir, "--frob info");
  EXPECT_EQ(top.status, 2);
  EXPECT_EQ(top.err, "sphshear: unknown option '--frob' (sphshear --help)\n");
  EXPECT_EQ(sphshear(dir, "--kokkos-threads=1 info").status, 0);
}

// `-` reads the input from standard input: the printed configuration fed back gives the same configuration.
TEST(Cli, ADashReadsTheInputFromStandardInput) {
  const fs::path dir = sph::test::fresh_dir("cli", "stdin");
  const Outcome printed = sphshear(dir, "run --print-config --set particles.n_per_side=7");
  ASSERT_EQ(printed.status, 0) << printed.err;
  { std::ofstream(dir / "in.toml") << printed.out; }
  const Outcome again = sphshear(dir, "run - --print-config < in.toml");
  ASSERT_EQ(again.status, 0) << again.err;
  EXPECT_EQ(again.out, printed.out);
  { std::ofstream(dir / "bad.toml") << "bogus = 1\n"; }
  const Outcome bad = sphshear(dir, "run - < bad.toml");
  EXPECT_EQ(bad.status, 2);
  EXPECT_CONTAINS(bad.err, "standard input:1:1: unknown top-level key 'bogus'");
  const Outcome two = sphshear(dir, "ensemble - - < in.toml");
  EXPECT_EQ(two.status, 2);
  EXPECT_CONTAINS(two.err, "standard input ('-') can be only one of the members' inputs");
}

TEST(Cli, AnExistingOutputIsRefusedUnlessOverwriteAndNeverTheInput) {
  const fs::path dir = sph::test::fresh_dir("cli", "overwrite");
  Outcome o = sphshear(dir, "run " + kQuick + " --set output.file=a.h5");
  ASSERT_EQ(o.status, 0) << o.err;
  const auto size = fs::file_size(dir / "a.h5");
  const auto time = fs::last_write_time(dir / "a.h5");
  o = sphshear(dir, "run " + kQuick + " --set output.file=a.h5");
  EXPECT_EQ(o.status, 5);
  EXPECT_CONTAINS(o.err, "exists");
  EXPECT_CONTAINS(o.err, "--overwrite");
  EXPECT_EQ(fs::file_size(dir / "a.h5"), size);
  EXPECT_EQ(fs::last_write_time(dir / "a.h5"), time);
  o = sphshear(dir, "run " + kQuick + " --set output.file=a.h5 --overwrite");
  EXPECT_EQ(o.status, 0) << o.err;
  EXPECT_TRUE(sph::validate_run_file((dir / "a.h5").string(), true).empty());
  EXPECT_FALSE(fs::exists(dir / "a.h5.lock"));
  EXPECT_FALSE(fs::exists(dir / "a.h5.part"));

  // The input as its own output, and a file that is not a run file: refused even with --overwrite.
  const std::string self = "[output]\nfile = \"self.toml\"\n[packing]\nstart = \"lattice\"\nperturbation = 0.0\n";
  std::ofstream(dir / "self.toml") << self;
  o = sphshear(dir, "run self.toml --progress none --overwrite");
  EXPECT_EQ(o.status, 5);
  EXPECT_CONTAINS(o.err, "is the input file");
  EXPECT_EQ(slurp(dir / "self.toml"), self);
  std::ofstream(dir / "notes.h5") << "my notes\n";
  o = sphshear(dir, "run " + kQuick + " --set output.file=notes.h5 --overwrite");
  EXPECT_EQ(o.status, 5);
  EXPECT_CONTAINS(o.err, "refusing to write over it");
  EXPECT_EQ(slurp(dir / "notes.h5"), "my notes\n");
}

TEST(Cli, ASecondWriterIsRefusedAndTheFirstFileSurvives) {
  const fs::path dir = sph::test::fresh_dir("cli", "second-writer");
  // The first run: 20 000 steps (strain 100), several seconds on one thread.
  const std::string first = "cd '" + dir.string() + "' && OMP_PROC_BIND=false '" + kExe + "' run " + kQuick +
                            " --set shear.total_strain=100 --set output.file=s.h5 >first.out 2>first.err";
  std::thread a([&] { EXPECT_EQ(std::system(first.c_str()), 0) << slurp(dir / "first.err"); });
  const auto t0 = std::chrono::steady_clock::now();
  while (!fs::exists(dir / "s.h5") && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(60))
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  ASSERT_TRUE(fs::exists(dir / "s.h5.lock"));
  const Outcome second = sphshear(dir, "run " + kQuick + " --set output.file=s.h5 --overwrite");
  a.join();
  EXPECT_EQ(second.status, 5);
  EXPECT_CONTAINS(second.err, "is in use by pid");
  EXPECT_CONTAINS(second.err, "shear.total_strain=100");  // names the holder's command
  const std::vector<std::string> problems = sph::validate_run_file((dir / "s.h5").string(), true);
  EXPECT_TRUE(problems.empty()) << problems.front();
}

TEST(Cli, AFileHeldOpenByAReaderIsNotReplaced) {
  const fs::path dir = sph::test::fresh_dir("cli", "held-open");
  ASSERT_EQ(sphshear(dir, "run " + kQuick + " --set output.file=r.h5").status, 0);
  const auto size = fs::file_size(dir / "r.h5");
  {
    const sph::h5::File reader = sph::h5::File::open((dir / "r.h5").string());  // HDF5 holds its file lock
    const Outcome o = sphshear(dir, "run " + kQuick + " --set output.file=r.h5 --overwrite");
    EXPECT_EQ(o.status, 5);
    EXPECT_CONTAINS(o.err, "is open in another process");
    EXPECT_EQ(reader.read_attribute_string("status"), "complete");
  }
  EXPECT_EQ(fs::file_size(dir / "r.h5"), size);
}

TEST(Cli, ABadOutputPathFailsBeforePacking) {
  const fs::path dir = sph::test::fresh_dir("cli", "bad-path");
  const auto t0 = std::chrono::steady_clock::now();
  // A random start packs for seconds; the missing directory must be found first.
  const Outcome o = sphshear(dir, "run --kokkos-threads=1 --progress none --set output.file=no/such/dir/x.h5");
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(o.status, 5);
  EXPECT_CONTAINS(o.err, "no/such/dir");
  EXPECT_EQ(o.err.find("packing:"), std::string::npos) << o.err;
  EXPECT_LT(seconds, 1.5);
}

TEST(Cli, SigtermDuringPackingStopsWithAMessageAndLeavesNothing) {
  const fs::path dir = sph::test::fresh_dir("cli", "sigterm");
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    (void)!std::freopen((dir / "child.err").c_str(), "w", stderr);
    (void)!std::freopen("/dev/null", "w", stdout);
    ::setenv("OMP_PROC_BIND", "false", 1);
    execl(kExe.c_str(), kExe.c_str(), "run", "--kokkos-threads=1", "--progress", "none", "--set",
          ("output.file=" + (dir / "p.h5").string()).c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  // The random start packs for several seconds; the lock file shows that the run has begun.
  const auto t0 = std::chrono::steady_clock::now();
  while (!fs::exists(dir / "p.h5.lock") && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(20))
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  ::kill(pid, SIGTERM);
  int raw = 0;
  ASSERT_EQ(waitpid(pid, &raw, 0), pid);
  ASSERT_TRUE(WIFEXITED(raw));
  EXPECT_EQ(WEXITSTATUS(raw), 130);
  EXPECT_CONTAINS(slurp(dir / "child.err"), "interrupted by signal 15 during packing");
  EXPECT_FALSE(fs::exists(dir / "p.h5"));
  EXPECT_FALSE(fs::exists(dir / "p.h5.part"));
  EXPECT_FALSE(fs::exists(dir / "p.h5.lock"));
}

TEST(Cli, PackingCollapseIsDetectedAndNamesHOverS) {
  const fs::path dir = sph::test::fresh_dir("cli", "collapse");
  for (const char* args : {"--set particles.h_over_s=1.5 --set packing.start=lattice --set packing.perturbation=0.2",
                           "--set particles.h_over_s=1.3 --set packing.start=lattice --set packing.perturbation=0.03"}) {
    const auto t0 = std::chrono::steady_clock::now();
    const Outcome o = sphshear(dir, std::string("run --kokkos-threads=1 --progress none --set output.file=c.h5 ") + args);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    EXPECT_EQ(o.status, 4) << o.err;
    EXPECT_CONTAINS(o.err, "packing collapsed");
    EXPECT_CONTAINS(o.err, "particles.h_over_s = 1.");
    EXPECT_EQ(o.err.find("unstable"), std::string::npos);
    EXPECT_FALSE(fs::exists(dir / "c.h5"));
    EXPECT_LT(seconds, 30.0);
  }
}

TEST(Cli, ValidateRequiresACompleteRunWhenAsked) {
  const fs::path dir = sph::test::fresh_dir("cli", "validate");
  ASSERT_EQ(sphshear(dir, "run " + kQuick + " --set output.file=v.h5").status, 0);
  EXPECT_EQ(sphshear(dir, "validate v.h5 --require-complete").status, 0);
  {
    sph::h5::File f = sph::h5::File::open((dir / "v.h5").string(), true);
    f.write_attribute("status", std::string("failed: interrupted by signal 2 at step 7 of 2000"));
  }
  EXPECT_EQ(sphshear(dir, "validate v.h5").status, 0);
  const Outcome o = sphshear(dir, "validate v.h5 --require-complete");
  EXPECT_EQ(o.status, 1);
  EXPECT_CONTAINS(o.err, "expected \"complete\"");
}

// A sweep of the default case alone (one class, one seed, the perfect lattice) into `out` beside `path`, with
// the step cap `cap` of its tier and `extra` TOML appended.
void write_one_class_sweep(const fs::path& path, long cap, const std::string& extra) {
  std::ofstream(path) << "[sweep]\nname='one'\noutput_dir='out'\nseeds=1\ndefault_tier='test'\n"
                         "[grid]\nspacing=[1e-4]\nshear_rate=[1000.0]\neta0=[0.1]\nB=[400.0]\n[tiers]\ntest="
                      << cap << "\n[base.packing]\nstart='lattice'\nperturbation=0.0\n" << extra;
}

TEST(Cli, OneSweepPerOutputDirectory) {
  const fs::path dir = sph::test::fresh_dir("cli", "sweep-lock");
  write_one_class_sweep(dir / "s.toml", 20000, "");
  fs::create_directories(dir / "out");
  {
    // Another sweep holds the directory: this one stops before it writes anything.
    const sph::OutputLock held((dir / "out" / "sweep.h5").string(), "the sweep file");
    const Outcome o = sphshear(dir, "sweep s.toml --progress none");
    EXPECT_EQ(o.status, 5) << o.err;
    EXPECT_CONTAINS(o.err, "is in use by pid " + std::to_string(::getpid()));
    EXPECT_FALSE(fs::exists(dir / "out" / "sweep.h5"));
  }
  EXPECT_FALSE(fs::exists(dir / "out" / "sweep.h5.lock"));
}

// SIGKILL of the sweep: its child gets SIGTERM from the kernel and stops as on SIGTERM, file kept.
TEST(Cli, AChildStopsWhenItsSweepIsKilled) {
  const fs::path dir = sph::test::fresh_dir("cli", "sweep-killed");
  write_one_class_sweep(dir / "s.toml", 0, "[base.shear]\ntotal_strain=500\n");
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    (void)!std::freopen("/dev/null", "w", stderr);
    (void)!std::freopen("/dev/null", "w", stdout);
    ::setenv("OMP_PROC_BIND", "false", 1);
    (void)!chdir(dir.c_str());
    execl(kExe.c_str(), kExe.c_str(), "sweep", "s.toml", "--progress", "none", "--threads-per-run", "1",
          static_cast<char*>(nullptr));
    _exit(127);
  }
  const fs::path run = dir / "out" / "runs" / "member-0000-seed1.h5";
  const auto t0 = std::chrono::steady_clock::now();
  while (!fs::exists(run) && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(30))
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  ASSERT_TRUE(fs::exists(run));
  ::kill(pid, SIGKILL);
  int raw = 0;
  ASSERT_EQ(waitpid(pid, &raw, 0), pid);
  // The child (100 000 steps: about a minute) ends within seconds, and says why in its file.
  const auto t1 = std::chrono::steady_clock::now();
  while (fs::exists(run.string() + ".lock") && std::chrono::steady_clock::now() - t1 < std::chrono::seconds(10))
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  EXPECT_FALSE(fs::exists(run.string() + ".lock"));
  EXPECT_EQ(sph::read_status(run.string()).rfind("failed: interrupted by signal 15", 0), 0u)
      << sph::read_status(run.string());
  EXPECT_TRUE(sph::validate_run_file(run.string(), false).empty());
}

TEST(FileSafety, CheckOutputPolicy) {
  const fs::path dir = sph::test::fresh_dir("cli", "policy");
  const std::string a = (dir / "a.txt").string();
  EXPECT_NO_THROW(sph::check_output(a, "--out", false, "", {}));  // absent
  EXPECT_THROW(sph::check_output((dir / "none" / "a.txt").string(), "--out", true, "", {}), sph::OutputError);
  sph::write_text_atomically(a, "# mine\nbody\n");
  EXPECT_EQ(slurp(a), "# mine\nbody\n");
  EXPECT_THROW(sph::check_output(a, "--out", false, "", {}, "# mine"), sph::OutputError);  // exists
  EXPECT_NO_THROW(sph::check_output(a, "--out", true, "", {}, "# mine"));                  // ours
  EXPECT_THROW(sph::check_output(a, "--out", true, "", {}, "# theirs"), sph::OutputError);  // not ours
  EXPECT_THROW(sph::check_output(a, "--out", true, "", {a}, "# mine"), sph::OutputError);   // the input
  fs::create_hard_link(a, dir / "b.txt");
  EXPECT_TRUE(sph::same_file(a, (dir / "b.txt").string()));
  EXPECT_THROW(sph::check_output((dir / "b.txt").string(), "--out", true, "", {a}, "# mine"), sph::OutputError);
  // No temporary file is left beside it.
  int files = 0;
  for (const auto& e : fs::directory_iterator(dir)) files += e.is_regular_file() ? 1 : 0;
  EXPECT_EQ(files, 2);
}

}  // namespace
