// Sweeps spread out: the pending runs shared over ranks (share_out), `sphshear sweep --list-jobs` for job
// arrays (the commands run on their own, and a later sweep collects their runs), and, in a build with MPI, a
// sweep over two ranks of mpirun that gives every run's results bit for bit as one process does.
#include <algorithm>
#include <array>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <unistd.h>

#include "io/h5io.hpp"
#include "io/run_file.hpp"
#include "study/sweep.hpp"
#include "study/sweep_comm.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;

namespace {

const std::string kExe = std::string(SPHSHEAR_BINARY_DIR) + "/sphshear";

struct Output {
  int status = -1;
  std::string out;
};

// Runs a shell command; its stdout, and its exit status.
Output shell(const std::string& cmd) {
  Output o;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return o;
  std::array<char, 4096> buf{};
  std::size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), p)) > 0) o.out.append(buf.data(), n);
  const int st = pclose(p);
  o.status = WIFEXITED(st) ? WEXITSTATUS(st) : 128;
  return o;
}

std::string write_spec(const std::string& dir, int seeds) {
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string path = dir + "/sweep.toml";
  // The tier runs four runs of 10, 34, 335 and 34 steps; with two seeds, seven (the check has one seed).
  std::ofstream(path) << sph::test::small_sweep(dir + "/out", seeds, "snapshot_every=0\n");
  return path;
}

// The names of the run files in `dir`, sorted.
std::vector<std::string> run_names(const std::string& dir) {
  return sph::test::file_names(sph::test::run_files(dir));
}

}  // namespace

TEST(SweepRanks, ShareOutGivesTheLongestFirstToTheLeastLoadedRank) {
  // Costs 10, 335, 34, 335, 1 over two ranks: 335 -> 0, 335 -> 1, 34 -> 0, 10 -> 1, 1 -> 1 (345 against 369).
  EXPECT_EQ(sph::share_out({10, 335, 34, 335, 1}, 2), (std::vector<int>{1, 0, 0, 1, 1}));
  EXPECT_EQ(sph::share_out({5, 5, 5}, 3), (std::vector<int>{0, 1, 2}));
  EXPECT_EQ(sph::share_out({7, 3}, 1), (std::vector<int>{0, 0}));
  EXPECT_EQ(sph::share_out({4, 4, 4, 4}, 2), (std::vector<int>{0, 1, 0, 1}));  // ties: the first listed, rank 0
  EXPECT_TRUE(sph::share_out({}, 4).empty());
}

TEST(SweepRanks, ListJobsWritesCommandsThatRunAloneAndASweepCollectsThem) {
  const std::string dir = (fs::temp_directory_path() / "sphshear-tests" / "list-jobs").string();
  const std::string spec = write_spec(dir, 1);
  const Output listed = shell("'" + kExe + "' sweep '" + spec + "' --list-jobs --threads-per-run 1 2>/dev/null");
  ASSERT_EQ(listed.status, 0);
  std::vector<std::string> commands;
  std::istringstream in(listed.out);
  for (std::string line; std::getline(in, line);) commands.push_back(line);
  ASSERT_EQ(commands.size(), 4u) << listed.out;
  for (const std::string& c : commands) {
    EXPECT_NE(c.find(" run /"), std::string::npos) << c;  // an absolute input path
    EXPECT_NE(c.find(" --resume"), std::string::npos) << c;
    EXPECT_NE(c.find(" --kokkos-threads=1"), std::string::npos) << c;
  }
  EXPECT_TRUE(run_names(dir + "/out/runs").empty());  // nothing run yet
  // Three of the four run, from another directory (the commands are self-contained).
  for (std::size_t k = 0; k < 3; ++k)
    EXPECT_EQ(shell("cd / && " + commands[k] + " >/dev/null 2>&1").status, 0) << commands[k];
  EXPECT_EQ(run_names(dir + "/out/runs").size(), 3u);
  // The list now holds only the fourth.
  const Output again = shell("'" + kExe + "' sweep '" + spec + "' --list-jobs --threads-per-run 1 2>/dev/null");
  ASSERT_EQ(again.status, 0);
  EXPECT_EQ(again.out, commands[3] + "\n");
  EXPECT_EQ(shell(commands[3] + " >/dev/null 2>&1").status, 0);
  // The sweep keeps all four and runs nothing.
  const Output collect = shell("'" + kExe + "' sweep '" + spec + "' --progress none 2>&1");
  ASSERT_EQ(collect.status, 0) << collect.out;
  EXPECT_NE(collect.out.find("4 runs: 0 done, 4 kept from before, 0 failed"), std::string::npos) << collect.out;
  const sph::h5::File sweep = sph::h5::File::open(dir + "/out/sweep.h5");
  const auto status = sweep.open_dataset("classes/status").read_int64s();
  EXPECT_EQ(std::count(status.begin(), status.end(), 2), 3) << collect.out;
}

#ifdef SPHSHEAR_TEST_MPIEXEC
TEST(SweepRanks, TwoMpiRanksGiveTheResultsOfOneProcessBitForBit) {
  // Two seeds: seven runs. One process (all in one ensemble child on one thread) against two ranks (each its
  // share in its own ensemble child on one thread).
  const std::string base = (fs::temp_directory_path() / "sphshear-tests" / "mpi-sweep").string();
  const std::string one = write_spec(base + "/one", 2), two = write_spec(base + "/two", 2);
  const Output a = shell("'" + kExe + "' sweep '" + one + "' --threads-per-run 1 --progress none 2>&1");
  ASSERT_EQ(a.status, 0) << a.out;
  // As root, Open MPI wants to be told; --bind-to none leaves each rank's child free to use the cores.
  const std::string mpirun = std::string(SPHSHEAR_TEST_MPIEXEC) + (geteuid() == 0 ? " --allow-run-as-root" : "") +
                             " --oversubscribe --bind-to none --mca btl self,vader --mca btl_vader_single_copy_mechanism none -np 2 ";
  const Output b = shell(mpirun + "'" + kExe + "' sweep '" + two + "' --threads-per-run 1 --progress none 2>&1");
  ASSERT_EQ(b.status, 0) << b.out;
  EXPECT_NE(b.out.find("7 pending runs over 2 ranks"), std::string::npos) << b.out;
  EXPECT_NE(b.out.find("7 runs: 7 done, 0 kept from before, 0 failed"), std::string::npos) << b.out;
  const std::vector<std::string> files = run_names(base + "/one/out/runs");
  ASSERT_EQ(files.size(), 7u);
  EXPECT_EQ(run_names(base + "/two/out/runs"), files);
  for (const std::string& f : files) {
    const sph::Results x = sph::read_results(base + "/one/out/runs/" + f);
    const sph::Results y = sph::read_results(base + "/two/out/runs/" + f);
    EXPECT_EQ(x.S_kin.value, y.S_kin.value) << f;
    EXPECT_EQ(x.S_pot.value, y.S_pot.value) << f;
    EXPECT_EQ(x.S_diss.value, y.S_diss.value) << f;
    EXPECT_EQ(x.P_tot.value, y.P_tot.value) << f;
    EXPECT_EQ(x.S_diss.stderr_, y.S_diss.stderr_) << f;
    const sph::h5::File fx = sph::h5::File::open(base + "/one/out/runs/" + f);
    const sph::h5::File fy = sph::h5::File::open(base + "/two/out/runs/" + f);
    EXPECT_EQ(fx.open_dataset("timeseries/stress_dissipative").read_doubles(),
              fy.open_dataset("timeseries/stress_dissipative").read_doubles()) << f;
  }
  // Rank 0's sweep file holds every class complete, as the one process's does.
  for (const std::string& d : {one, two}) {
    const sph::h5::File sweep = sph::h5::File::open(fs::path(d).parent_path().string() + "/out/sweep.h5");
    const auto status = sweep.open_dataset("classes/status").read_int64s();
    EXPECT_EQ(std::count(status.begin(), status.end(), 2), 3) << d;
  }
}
#endif
