// The ensemble engine and the stored (Verlet) neighbour list: members of an ensemble evolve exactly as the
// same runs alone, finished members drop out without disturbing the others, the exact list filtered from the
// stored one equals a brute-force search at every step under strong shear, the rebuild criterion's bound,
// and the run driver's per-member files and failures.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <sstream>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include <sys/wait.h>

#include <gtest/gtest.h>

#include "backends.hpp"
#include "cell_list.hpp"
#include "app/engine_environment.hpp"
#include "io/config.hpp"
#include "engine/ensemble.hpp"
#include "pair_scatter.hpp"
#include "engine/run.hpp"
#include "io/run_file.hpp"
#include "test_util.hpp"
#include "engine/simulation.hpp"

namespace fs = std::filesystem;

namespace {

template <class E>
class EnsembleEngine : public ::testing::Test {};
TYPED_TEST_SUITE(EnsembleEngine, sph::test::Backends, sph::test::BackendName);

// Three members that differ in every per-member parameter (B, eta0, shear rate, hence dt and offset).
std::vector<sph::Config> three_members() {
  std::vector<sph::Config> out;
  const double B[3] = {400.0, 4.0e4, 1.0e3}, eta0[3] = {0.1, 0.01, 1.0}, rate[3] = {1000.0, 300.0, 5000.0};
  for (int k = 0; k < 3; ++k) {
    sph::Config c = sph::default_config();
    c.fluid.B = B[k];
    c.fluid.eta0 = eta0[k];
    c.shear.shear_rate = rate[k];
    out.push_back(c);
  }
  return out;
}

// A perturbed lattice with the streaming velocity, prepared.
template <class E>
sph::Simulation<E> start(const sph::Config& c, unsigned seed, const sph::EngineOptions& options = sph::EngineOptions()) {
  sph::Simulation<E> sim(c, sph::Boundary::LeesEdwards, E(), options);
  sim.perturb(0.2, seed);
  sim.set_streaming_velocity();
  sim.prepare();
  return sim;
}

using sph::test::max_abs_diff;

// Members of an ensemble against the same runs alone, with the given run.pair_list.
template <class E>
void expect_members_equal_runs_alone(const std::string& pair_list) {
  std::vector<sph::Config> configs = three_members();
  for (auto& c : configs) c.run.pair_list = pair_list;
  std::vector<sph::Simulation<E>> alone;
  sph::Ensemble<E> ens(configs);
  for (int k = 0; k < 3; ++k) {
    alone.push_back(start<E>(configs[k], 10 + k));
    ens.set_state(k, alone[k].positions(), alone[k].velocities());
  }
  ens.prepare();
  // Member 1 stops after 40 steps (a finished run); the others go on to 120.
  for (int step = 1; step <= 120; ++step) {
    if (step == 41) ens.set_active(1, false);
    ens.step();
    for (int k = 0; k < 3; ++k)
      if (k != 1 || step <= 40) alone[k].step();
  }
  // A full list gathers each particle's sums in its own work item: the same arithmetic in the same order
  // whatever the batch, bit for bit. A half list's row blocks (MemberData::blocks) follow the threads and
  // the active members: on two threads the ensemble's members take two blocks while three are active and
  // one once two are (a rebuild each time that changes), the runs alone two. Other blocks add the same
  // terms in another grouping: round-off (about 1e-16 relative per sum), which 120 steps amplify to at
  // most about 1e-13 here. On one thread every run has one block: bit for bit.
  const bool exact = pair_list == "full" || E().concurrency() == 1;
  for (int k = 0; k < 3; ++k) {
    SCOPED_TRACE(k);
    const sph::Derived d = sph::derive(configs[k]);
    const double v_scale = configs[k].shear.shear_rate * d.L;
    EXPECT_EQ(ens.step_count(k), k == 1 ? 40 : 120);
    EXPECT_LE(max_abs_diff(ens.positions(k), alone[k].positions()), exact ? 0.0 : 1e-12 * d.L);
    EXPECT_LE(max_abs_diff(ens.velocities(k), alone[k].velocities()), exact ? 0.0 : 1e-11 * v_scale);
    EXPECT_LE(max_abs_diff(ens.densities(k), alone[k].densities()), exact ? 0.0 : 1e-13 * configs[k].fluid.rho0);
    if (exact || pair_list == "full") {
      EXPECT_EQ(ens.list_builds(k), alone[k].list_builds());
    } else {  // up to two rebuilds for a change of the blocks
      EXPECT_GE(ens.list_builds(k), alone[k].list_builds());
      EXPECT_LE(ens.list_builds(k), alone[k].list_builds() + 2);
    }
    // Stress sums: one team per member in the ensemble; alone, a member may get all threads, which changes
    // the order of the reduction (round-off only; equal on one thread).
    const sph::StateSums a = ens.sums(k), b = alone[k].sums();
    double scale = 0.0, diff = 0.0;
    for (int q = 0; q < 9; ++q) {
      scale = std::max({scale, std::fabs(b.potential.t[q]), std::fabs(b.dissipative.t[q])});
      diff = std::max({diff, std::fabs(a.potential.t[q] - b.potential.t[q]),
                       std::fabs(a.dissipative.t[q] - b.dissipative.t[q])});
    }
    ASSERT_GT(scale, 0.0);
    if (E().concurrency() == 1) {
      EXPECT_EQ(diff, 0.0);
    }
    EXPECT_LE(diff, exact ? 1e-12 * scale : 1e-10 * scale);
  }
}

TYPED_TEST(EnsembleEngine, MembersEqualTheSameRunsAloneFullList) { expect_members_equal_runs_alone<TypeParam>("full"); }
TYPED_TEST(EnsembleEngine, MembersEqualTheSameRunsAloneHalfList) { expect_members_equal_runs_alone<TypeParam>("half"); }

using sph::test::ScopedEnv;

#if defined(KOKKOS_ENABLE_OPENMP) && defined(KOKKOS_ENABLE_SERIAL)
// Tests of a threaded backend (its results against the same runs on Serial, on however many threads).
template <class E>
class ThreadedEngine : public ::testing::Test {};
TYPED_TEST_SUITE(ThreadedEngine, sph::test::ThreadedBackends, sph::test::BackendName);

// An ensemble whose half-list launches take a member per work item (PairScatter::member_items: here 4
// members, then 2 once two have finished, on however many threads) gives each member the same bits as the
// same run alone on one thread: the Serial backend, in the same process.
TYPED_TEST(ThreadedEngine, MemberItemsEqualRunsAloneOnSerial) {
  std::vector<sph::Config> configs = three_members();
  configs.push_back(configs[0]);
  configs[3].shear.shear_rate = 2000.0;
  for (auto& c : configs) c.run.pair_list = "half";
  const int threads = TypeParam().concurrency();
  const bool items = sph::PairScatter<TypeParam>::members_keep_threads_busy(threads, 4) &&
                     sph::PairScatter<TypeParam>::members_keep_threads_busy(threads, 2);
  if (!items) GTEST_SKIP() << "4 and 2 members on " << threads << " threads take the launches by rows";
  std::vector<sph::Simulation<Kokkos::Serial>> alone;
  sph::Ensemble<TypeParam> ens(configs);
  for (int k = 0; k < 4; ++k) {
    alone.push_back(start<Kokkos::Serial>(configs[k], 20 + k));
    ens.set_state(k, alone[k].positions(), alone[k].velocities());
  }
  ens.prepare();
  // Members 1 and 3 stop after 50 steps; the others go on to 150 (with rebuilds and filters on the way).
  for (int step = 1; step <= 150; ++step) {
    if (step == 51) {
      ens.set_active(1, false);
      ens.set_active(3, false);
    }
    ens.step();
    for (int k = 0; k < 4; ++k)
      if ((k != 1 && k != 3) || step <= 50) alone[k].step();
  }
  for (int k = 0; k < 4; ++k) {
    SCOPED_TRACE(k);
    EXPECT_EQ(ens.step_count(k), k == 1 || k == 3 ? 50 : 150);
    EXPECT_GT(ens.list_builds(k), 1);
    EXPECT_EQ(ens.list_builds(k), alone[k].list_builds());
    EXPECT_EQ(max_abs_diff(ens.positions(k), alone[k].positions()), 0.0);
    EXPECT_EQ(max_abs_diff(ens.velocities(k), alone[k].velocities()), 0.0);
    EXPECT_EQ(max_abs_diff(ens.accelerations(k), alone[k].accelerations()), 0.0);
    EXPECT_EQ(max_abs_diff(ens.densities(k), alone[k].densities()), 0.0);
    EXPECT_EQ(max_abs_diff(ens.pressures(k), alone[k].pressures()), 0.0);
  }
}

// Row blocks (MemberData::blocks): each block's work item writes only its own particles and runs its rows in
// index order, so a run with S blocks gives the same bits on any thread count: OpenMP (however many threads)
// against Serial, for S = 2 and 3, through rebuilds and filters. S blocks differ from the classic half list
// (one block) at round-off only: a pair of two blocks is computed in both rows, with the same terms.
TYPED_TEST(ThreadedEngine, RowBlocksGiveTheSameBitsOnAnyThreadCount) {
  sph::Config c = three_members()[0];
  c.run.pair_list = "half";
  const sph::Derived d = sph::derive(c);
  sph::Simulation<Kokkos::Serial> classic = start<Kokkos::Serial>(c, 31);
  EXPECT_EQ(classic.row_blocks(), 1);
  for (int step = 1; step <= 150; ++step) classic.step();
  // The force rows read the kept pair geometry or recompute it (then the positions come from the partner
  // mirror too, PairScatter::mirrors).
  for (const char* geometry : {"keep", "recompute"})
  for (const int blocks : {2, 3}) {
    sph::EngineOptions options;
    options.pair_geometry = std::string(geometry) == "keep" ? sph::PairGeometry::Keep : sph::PairGeometry::Recompute;
    SCOPED_TRACE(::testing::Message() << blocks << " row blocks, pair geometry " << geometry);
    sph::Simulation<Kokkos::Serial> serial = start<Kokkos::Serial>(c, 31, options);
    sph::Simulation<TypeParam> openmp = start<TypeParam>(c, 31, options);
    serial.set_row_blocks(blocks);
    openmp.set_row_blocks(blocks);
    serial.prepare();
    openmp.prepare();
    for (int step = 1; step <= 150; ++step) {
      serial.step();
      openmp.step();
    }
    EXPECT_EQ(serial.row_blocks(), blocks);
    EXPECT_EQ(openmp.row_blocks(), blocks);
    EXPECT_GT(openmp.list_builds(), 2);
    EXPECT_EQ(openmp.list_builds(), serial.list_builds());
    EXPECT_EQ(max_abs_diff(openmp.positions(), serial.positions()), 0.0);
    EXPECT_EQ(max_abs_diff(openmp.velocities(), serial.velocities()), 0.0);
    EXPECT_EQ(max_abs_diff(openmp.accelerations(), serial.accelerations()), 0.0);
    EXPECT_EQ(max_abs_diff(openmp.densities(), serial.densities()), 0.0);
    EXPECT_EQ(max_abs_diff(openmp.pressures(), serial.pressures()), 0.0);
    EXPECT_EQ(classic.list_builds() + 1, serial.list_builds());  // + the build of the second prepare()
    EXPECT_LE(max_abs_diff(serial.positions(), classic.positions()), 1e-12 * d.L);
    EXPECT_LE(max_abs_diff(serial.velocities(), classic.velocities()), 1e-11 * c.shear.shear_rate * d.L);
    EXPECT_LE(max_abs_diff(serial.densities(), classic.densities()), 1e-13 * c.fluid.rho0);
    // The stress sums count a pair of two blocks half in each row: the same sums to round-off.
    const sph::StateSums a = serial.sums(), b = classic.sums();
    for (int q = 0; q < 9; ++q) {
      SCOPED_TRACE(q);
      EXPECT_NEAR(a.potential.t[q], b.potential.t[q], 1e-10 * std::fabs(b.potential.t[0]));
      EXPECT_NEAR(a.dissipative.t[q], b.dissipative.t[q], 1e-10 * std::fabs(b.dissipative.t[2]));
    }
    EXPECT_NEAR(a.dissipation, b.dissipation, 1e-10 * std::fabs(b.dissipation));
    EXPECT_GT(b.dissipation, 0.0);
    // Newton's third law holds bit for bit for a pair of two blocks too (the pair terms are symmetric in
    // (i, j)), so the peculiar momentum stays at round-off.
    const double p_scale = d.mass * c.shear.shear_rate * d.L * d.n_particles;
    for (int a2 = 0; a2 < 3; ++a2) EXPECT_LE(std::fabs(a.momentum_peculiar[a2]), 1e-12 * p_scale);
    // The neighbour sets, unfolded by the blocks' rule (each pair once per particle).
    const auto sets = serial.neighbor_sets();
    EXPECT_EQ(sets, openmp.neighbor_sets());
    std::size_t entries = 0;
    for (const auto& row : sets) {
      entries += row.size();
      EXPECT_TRUE(std::adjacent_find(row.begin(), row.end()) == row.end());
    }
    EXPECT_GT(entries, 20u * sets.size());
  }
}

// In an ensemble the blocks follow the active members (Ensemble::next_row_blocks): two members on two
// threads take one block each; once one has finished, the other is rebuilt with two blocks at its next
// step. Its results are the same bits as a Serial run that switches to two blocks at the same step.
TYPED_TEST(ThreadedEngine, RowBlocksFollowTheActiveMembers) {
  if (TypeParam().concurrency() != 2) GTEST_SKIP() << "written for 2 threads";
  std::vector<sph::Config> configs = three_members();
  configs.resize(2);
  for (auto& c : configs) c.run.pair_list = "half";
  sph::Ensemble<TypeParam> ens(configs);
  sph::Simulation<Kokkos::Serial> alone = start<Kokkos::Serial>(configs[0], 5);
  sph::Simulation<Kokkos::Serial> other = start<Kokkos::Serial>(configs[1], 6);
  ens.set_state(0, alone.positions(), alone.velocities());
  ens.set_state(1, other.positions(), other.velocities());
  ens.prepare();
  EXPECT_EQ(ens.row_blocks(0), 1);
  for (int step = 1; step <= 150; ++step) {
    if (step == 51) {
      ens.set_active(1, false);
      alone.set_row_blocks(2);  // rebuilt at its next step, as the ensemble's member 0
    }
    ens.step();
    alone.step();
  }
  EXPECT_EQ(ens.row_blocks(0), 2);
  EXPECT_EQ(ens.row_blocks(1), 1);
  EXPECT_EQ(alone.row_blocks(), 2);
  EXPECT_EQ(ens.list_builds(0), alone.list_builds());
  EXPECT_EQ(max_abs_diff(ens.positions(0), alone.positions()), 0.0);
  EXPECT_EQ(max_abs_diff(ens.velocities(0), alone.velocities()), 0.0);
  EXPECT_EQ(max_abs_diff(ens.accelerations(0), alone.accelerations()), 0.0);
  EXPECT_EQ(max_abs_diff(ens.densities(0), alone.densities()), 0.0);
}

TEST(RowBlockOptions, BadValuesAreRefused) {
  sph::Config c = three_members()[0];
  c.run.pair_list = "half";
  sph::Simulation<Kokkos::Serial> sim(c);
  EXPECT_THROW(sim.set_row_blocks(-1), std::invalid_argument);
  EXPECT_THROW(sim.set_row_blocks(1001), std::invalid_argument);
  c.run.pair_list = "full";
  sph::Simulation<Kokkos::Serial> full(c);
  EXPECT_THROW(full.set_row_blocks(2), std::invalid_argument);
  EXPECT_NO_THROW(full.set_row_blocks(1));
}
#endif

// The half list (each pair once, scattered to both particles) against the full list (each pair gathered
// twice): the same pair terms, summed in another order, so the same trajectory to round-off; the same
// neighbour sets and rebuild steps.
TYPED_TEST(EnsembleEngine, HalfListEqualsFullList) {
  sph::Config c = three_members()[0];
  c.run.pair_list = "full";
  sph::Simulation<TypeParam> full = start<TypeParam>(c, 7);
  c.run.pair_list = "half";
  sph::Simulation<TypeParam> half = start<TypeParam>(c, 7);
  const sph::Derived d = sph::derive(c);
  for (int step = 1; step <= 100; ++step) {
    full.step();
    half.step();
  }
  EXPECT_EQ(half.list_builds(), full.list_builds());
  EXPECT_GT(full.list_builds(), 1);
  EXPECT_LE(max_abs_diff(half.positions(), full.positions()), 1e-12 * d.L);
  EXPECT_LE(max_abs_diff(half.velocities(), full.velocities()), 1e-11 * c.shear.shear_rate * d.L);
  EXPECT_LE(max_abs_diff(half.densities(), full.densities()), 1e-13 * c.fluid.rho0);
  EXPECT_GT(max_abs_diff(half.velocities(), std::vector<double>(3 * d.n_particles, 0.0)), 0.0);
  const sph::StateSums a = half.sums(), b = full.sums();
  for (int q = 0; q < 9; ++q) {
    SCOPED_TRACE(q);
    EXPECT_NEAR(a.potential.t[q], b.potential.t[q], 1e-10 * std::fabs(b.potential.t[0]));
    EXPECT_NEAR(a.dissipative.t[q], b.dissipative.t[q], 1e-10 * std::fabs(b.dissipative.t[2]) + 1e-300);
    EXPECT_NEAR(a.kinetic.t[q], b.kinetic.t[q], 1e-10 * std::fabs(b.kinetic.t[0]));
  }
  EXPECT_NEAR(a.dissipation, b.dissipation, 1e-10 * std::fabs(b.dissipation));
  EXPECT_GT(b.dissipation, 0.0);
  // Momentum: the half list applies f_ji = -f_ij exactly, so the peculiar momentum stays at round-off.
  const double p_scale = d.mass * c.shear.shear_rate * d.L * d.n_particles;
  for (int a2 = 0; a2 < 3; ++a2) EXPECT_LE(std::fabs(a.momentum_peculiar[a2] - b.momentum_peculiar[a2]), 1e-12 * p_scale);
}


// Kept pair geometry (EngineOptions::pair_geometry = Keep) against recomputed (Recompute), for both list
// kinds: the same bits after 100 steps with rebuilds.
template <class E>
void expect_kept_geometry_equals_recomputed(const std::string& pair_list) {
  sph::Config c = three_members()[1];
  c.run.pair_list = pair_list;
  std::vector<double> x[2], v[2], rho[2];
  std::int64_t builds[2] = {0, 0};
  const sph::PairGeometry modes[2] = {sph::PairGeometry::Keep, sph::PairGeometry::Recompute};
  for (int m = 0; m < 2; ++m) {
    sph::EngineOptions options;
    options.pair_geometry = modes[m];
    sph::Simulation<E> sim = start<E>(c, 11, options);
    EXPECT_EQ(sim.keeps_pair_geometry(), m == 0);
    for (int step = 0; step < 100; ++step) sim.step();
    x[m] = sim.positions();
    v[m] = sim.velocities();
    rho[m] = sim.densities();
    builds[m] = sim.list_builds();
  }
  EXPECT_GT(builds[0], 1);
  EXPECT_EQ(builds[0], builds[1]);
  EXPECT_EQ(x[0], x[1]);
  EXPECT_EQ(v[0], v[1]);
  EXPECT_EQ(rho[0], rho[1]);
  EXPECT_GT(max_abs_diff(v[0], std::vector<double>(v[0].size(), 0.0)), 0.0);
}

TYPED_TEST(EnsembleEngine, KeptPairGeometryEqualsRecomputedHalfList) { expect_kept_geometry_equals_recomputed<TypeParam>("half"); }
TYPED_TEST(EnsembleEngine, KeptPairGeometryEqualsRecomputedFullList) { expect_kept_geometry_equals_recomputed<TypeParam>("full"); }

TYPED_TEST(EnsembleEngine, PairGeometryAutoKeepsItForASmallCellOnTheHost) {
  const bool host = std::is_same<typename TypeParam::memory_space, Kokkos::HostSpace>::value;
  EXPECT_EQ(start<TypeParam>(sph::default_config(), 3).keeps_pair_geometry(), host);  // 1000 particles: about 1 MB
}

// A step in one launch (kernels/step_launch.hpp: host backends, half lists by row blocks, at most one block
// per thread) against a launch per phase (set_one_launch(false), as SPHSHEAR_STEP_LAUNCHES = split): the
// same bits through 150 steps with rebuilds and filters, for a lone member (as many row blocks as threads),
// two members (one block each; in one launch only with two threads or more) and three (never in one launch
// on one or two threads). Every step without a
// rebuild runs whole in the one launch; a step with one stops after the kick and runs the rest as separate
// launches.
template <class E>
void expect_one_launch_equals_split(const int members) {
  std::vector<sph::Config> configs = three_members();
  configs.resize(members);
  for (auto& c : configs) c.run.pair_list = "half";
  sph::Ensemble<E> one(configs), split(configs);
  split.set_one_launch(false);
  EXPECT_TRUE(one.one_launch());
  EXPECT_FALSE(split.one_launch());
  for (int k = 0; k < members; ++k) {
    sph::Simulation<E> alone = start<E>(configs[k], 50 + k);
    one.set_state(k, alone.positions(), alone.velocities());
    split.set_state(k, alone.positions(), alone.velocities());
  }
  one.prepare();
  split.prepare();
  const int steps = 150;
  for (int step = 1; step <= steps; ++step) {
    one.step();
    split.step();
  }
  const bool host = std::is_same<typename E::memory_space, Kokkos::HostSpace>::value;
  const int threads = E().concurrency();
  const bool applies = host && members * one.row_blocks(0) <= threads;
  std::int64_t rebuild_steps = 0;
  for (int k = 0; k < members; ++k) {
    SCOPED_TRACE(k);
    EXPECT_EQ(one.row_blocks(k), split.row_blocks(k));
    if (members == 1) {
      EXPECT_EQ(one.row_blocks(k), host ? threads : 1);
    }
    EXPECT_GT(one.list_builds(k), 2);
    EXPECT_EQ(one.list_builds(k), split.list_builds(k));
    EXPECT_GT(one.pair_list_filters(k), one.list_builds(k));  // filters between the rebuilds too
    EXPECT_EQ(one.pair_list_filters(k), split.pair_list_filters(k));
    EXPECT_EQ(max_abs_diff(one.positions(k), split.positions(k)), 0.0);
    EXPECT_EQ(max_abs_diff(one.velocities(k), split.velocities(k)), 0.0);
    EXPECT_EQ(max_abs_diff(one.accelerations(k), split.accelerations(k)), 0.0);
    EXPECT_EQ(max_abs_diff(one.densities(k), split.densities(k)), 0.0);
    EXPECT_EQ(max_abs_diff(one.pressures(k), split.pressures(k)), 0.0);
    rebuild_steps += one.list_builds(k) - 1;  // the build of prepare() is not a step's
  }
  EXPECT_EQ(split.one_launch_steps(), 0);
  if (applies) {
    // A step of the batch stops after the kick when any member rebuilds. With two members this is at most
    // the sum of their rebuilds; with one, exactly its rebuilds (no filtered row outgrew the capacity).
    if (members == 1) {
      EXPECT_EQ(one.one_launch_steps(), steps - rebuild_steps);
    } else {
      EXPECT_GE(one.one_launch_steps(), steps - rebuild_steps);
    }
    EXPECT_GT(one.one_launch_steps(), steps / 2);
  } else {
    EXPECT_EQ(one.one_launch_steps(), 0);
  }
}

TYPED_TEST(EnsembleEngine, StepInOneLaunchEqualsALaunchPerPhaseLoneMember) { expect_one_launch_equals_split<TypeParam>(1); }
TYPED_TEST(EnsembleEngine, StepInOneLaunchEqualsALaunchPerPhaseTwoMembers) { expect_one_launch_equals_split<TypeParam>(2); }
// Three members on two threads take two blocks each: more blocks than threads, so a launch per phase.
TYPED_TEST(EnsembleEngine, StepInOneLaunchEqualsALaunchPerPhaseThreeMembers) { expect_one_launch_equals_split<TypeParam>(3); }

TYPED_TEST(EnsembleEngine, StepLaunchesFromTheOptions) {
  const sph::Config c = sph::default_config();
  sph::EngineOptions split;
  split.one_launch = false;
  EXPECT_FALSE(sph::Simulation<TypeParam>(c, sph::Boundary::LeesEdwards, TypeParam(), split).ensemble().one_launch());
  EXPECT_TRUE(sph::Simulation<TypeParam>(c).ensemble().one_launch());
}

// The programs' reading of the engine options from the environment (src/app/engine_environment.hpp): each
// variable's values, and another value refused with the variable's name and what is allowed.
TEST(EngineEnvironment, OptionsFromTheEnvironment) {
  {
    const sph::EngineOptions o = sph::engine_options_from_environment();
    EXPECT_EQ(o.pair_geometry, sph::PairGeometry::Auto);
    EXPECT_EQ(o.row_blocks, 0);
    EXPECT_TRUE(o.one_launch);
    EXPECT_EQ(o.check_every, 16);
  }
  {
    const ScopedEnv a("SPHSHEAR_PAIR_GEOMETRY", "recompute"), b("SPHSHEAR_ROW_BLOCKS", "3"),
        c("SPHSHEAR_STEP_LAUNCHES", "split"), d("SPHSHEAR_CHECK_EVERY", "5");
    const sph::EngineOptions o = sph::engine_options_from_environment();
    EXPECT_EQ(o.pair_geometry, sph::PairGeometry::Recompute);
    EXPECT_EQ(o.row_blocks, 3);
    EXPECT_FALSE(o.one_launch);
    EXPECT_EQ(o.check_every, 5);
  }
  {
    const ScopedEnv a("SPHSHEAR_PAIR_GEOMETRY", "keep"), b("SPHSHEAR_ROW_BLOCKS", "auto"),
        c("SPHSHEAR_STEP_LAUNCHES", "auto");
    const sph::EngineOptions o = sph::engine_options_from_environment();
    EXPECT_EQ(o.pair_geometry, sph::PairGeometry::Keep);
    EXPECT_EQ(o.row_blocks, 0);
    EXPECT_TRUE(o.one_launch);
  }
  const std::pair<const char*, const char*> bad[] = {{"SPHSHEAR_PAIR_GEOMETRY", "sometimes"},
                                                     {"SPHSHEAR_ROW_BLOCKS", "0"},
                                                     {"SPHSHEAR_ROW_BLOCKS", "2x"},
                                                     {"SPHSHEAR_STEP_LAUNCHES", "one"},
                                                     {"SPHSHEAR_CHECK_EVERY", "1000001"}};
  for (const auto& [name, value] : bad) {
    const ScopedEnv env(name, value);
    try {
      sph::engine_options_from_environment();
      ADD_FAILURE() << name << " = " << value << " was accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(std::string(name) + " = '" + value + "'"), std::string::npos) << e.what();
    }
  }
}

TYPED_TEST(EnsembleEngine, MembersMustShareParticleCountAndCells) {
  std::vector<sph::Config> configs = three_members();
  configs[2].particles.n_per_side = 12;
  try {
    sph::Ensemble<TypeParam> ens(configs);
    FAIL() << "no error for members of different sizes";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("member 2 has 1728 particles"), std::string::npos) << e.what();
  }
}

// Brute-force neighbour sets within 2h with the Lees–Edwards minimum image, by explicit image search.
std::vector<std::vector<int>> brute_force_sets(const std::vector<double>& x, double L, double delta, double cutoff) {
  const int n = static_cast<int>(x.size() / 3);
  std::vector<std::vector<int>> out(n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      if (j == i) continue;
      bool near = false;
      for (int kx = -1; kx <= 1 && !near; ++kx)
        for (int ky = -1; ky <= 1 && !near; ++ky)
          for (int kz = -2; kz <= 2 && !near; ++kz) {
            const double d[3] = {x[3 * i] - x[3 * j] - kx * L, x[3 * i + 1] - x[3 * j + 1] - ky * L,
                                 x[3 * i + 2] - x[3 * j + 2] - kx * delta - kz * L};
            near = d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < cutoff * cutoff;
          }
      if (near) out[i].push_back(j);
    }
  return out;
}

// Shear of `strain_per_step` and random motion of `kick` (in gammadot s): after every step the pairs within 2h
// of the pair list (filtered from the stored list with its pair skin, and reused while it cannot miss a
// pair) must equal the brute-force search. A pair that sits within round-off of 2h could be classified
// either way by the two distance formulas: none is allowed closer than 1e-9 h. Returns the list builds and
// the pair-list filters.
template <class E>
std::pair<std::int64_t, std::int64_t> expect_lists_exact(double strain_per_step, double kick, int steps) {
  sph::Config c = sph::default_config();
  c.fluid.eta0 = 1e-3;
  sph::Simulation<E> sim(c);
  sim.perturb(0.3, 7);
  sim.set_streaming_velocity();
  sim.set_time_step(strain_per_step / c.shear.shear_rate);
  {
    std::vector<double> v = sim.velocities();
    for (std::size_t q = 0; q < v.size(); ++q) v[q] += kick * c.shear.shear_rate * sim.derived().s * std::sin(1.7 * q);
    sim.set_state(sim.positions(), v);
  }
  sim.prepare();
  const double cutoff = 2.0 * sim.derived().h, L = sim.derived().L;
  for (int step = 1; step <= steps; ++step) {
    sim.step();
    const auto got = sim.ensemble().current_neighbor_sets(0);
    const auto want = brute_force_sets(sim.positions(), L, sim.offset(), cutoff);
    int mismatches = 0;
    for (std::size_t i = 0; i < want.size(); ++i)
      if (got[i] != want[i]) ++mismatches;
    EXPECT_EQ(mismatches, 0) << "step " << step;
    if (mismatches) break;
  }
  return {sim.list_builds(), sim.ensemble().pair_list_filters(0)};
}

// The stress sums of a sample (kernels/stress.hpp: half lists, on the host in lane sums) against a direct sum
// over every pair within 2h, found by explicit image search with its own Lees–Edwards shifts (the velocity
// jump included), for a disordered, sheared state after some steps: the potential and dissipative tensors and
// the dissipation, to round-off.
TYPED_TEST(EnsembleEngine, SampleStressEqualsADirectPairSum) {
  sph::Config c = sph::default_config();
  sph::Simulation<TypeParam> sim = start<TypeParam>(c, 23);
  for (int step = 0; step < 37; ++step) sim.step();
  const sph::Sample got = sim.sample();
  const std::vector<double> x = sim.positions(), v = sim.velocities(), rho = sim.densities(), P = sim.pressures();
  const sph::Derived& d = sim.derived();
  const sph::SPHParams params = sim.params();
  const sph::PairConstants pc = sph::pair_constants<sph::DefaultPairModel>(params);
  const double L = d.L, delta = sim.offset(), jump = c.shear.shear_rate * L, cut = 2.0 * d.h;
  ASSERT_GT(delta, 0.0);
  const int n = static_cast<int>(rho.size());
  double pot[9] = {}, diss[9] = {}, dissipation = 0.0;
  int pairs = 0;
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j)
      for (int kx = -1; kx <= 1; ++kx)
        for (int ky = -1; ky <= 1; ++ky)
          for (int kz = -2; kz <= 2; ++kz) {
            double r[3] = {x[3 * i] - x[3 * j] - kx * L, x[3 * i + 1] - x[3 * j + 1] - ky * L,
                           x[3 * i + 2] - x[3 * j + 2] - kx * delta - kz * L};
            if (r[0] * r[0] + r[1] * r[1] + r[2] * r[2] >= cut * cut) continue;
            double dv[3] = {v[3 * i] - v[3 * j], v[3 * i + 1] - v[3 * j + 1], v[3 * i + 2] - v[3 * j + 2] - kx * jump};
            const sph::PairTerms t = sph::pair_terms<sph::DefaultPairModel>(pc, r, dv, P[i] / (rho[i] * rho[i]), P[j] / (rho[j] * rho[j]),
                                                     1.0 / rho[i], 1.0 / rho[j]);
            for (int a = 0; a < 3; ++a)
              for (int b = 0; b < 3; ++b) {
                pot[3 * a + b] += r[a] * t.pot * r[b];
                diss[3 * a + b] += r[a] * t.diss * r[b];
              }
            dissipation -= t.diss * (dv[0] * r[0] + dv[1] * r[1] + dv[2] * r[2]);
            ++pairs;
          }
  EXPECT_GT(pairs, 14 * n);
  const double V = L * L * L;
  const double pot_scale = std::fabs(pot[0]) / V, diss_scale = std::fabs(diss[2]) / V;
  ASSERT_GT(diss_scale, 0.0);
  for (int q = 0; q < 9; ++q) {
    SCOPED_TRACE(q);
    EXPECT_NEAR(got.stress_potential[q], pot[q] / V, 1e-11 * pot_scale);
    EXPECT_NEAR(got.stress_dissipative[q], diss[q] / V, 1e-11 * diss_scale);
  }
  const sph::StateSums sums = sim.sums();
  EXPECT_GT(dissipation, 0.0);
  EXPECT_NEAR(sums.dissipation, dissipation, 1e-11 * dissipation);
}

TYPED_TEST(EnsembleEngine, StoredListNeverMissesAPairUnderStrongShear) {
  // Strain 0.02 per step and fast random motion: the stored list must be rebuilt often.
  const auto [builds, filters] = expect_lists_exact<TypeParam>(0.02, 0.3, 60);
  EXPECT_GT(builds, 5);   // the criterion did trigger rebuilds
  EXPECT_LT(builds, 61);  // and not at every step
  EXPECT_GE(filters, builds);
}

TYPED_TEST(EnsembleEngine, PairListNeverMissesAPairWhileReused) {
  // Strain 0.002 per step and slower random motion: the pair list is reused for several steps and filtered
  // again between the rebuilds of the stored list.
  const auto [builds, filters] = expect_lists_exact<TypeParam>(0.002, 0.05, 200);
  EXPECT_GT(builds, 1);
  EXPECT_GT(filters, builds + 3);  // filtered again without a rebuild
  EXPECT_LT(filters, 100);         // and reused: fewer filters than half the steps
}

TYPED_TEST(EnsembleEngine, SkinChangesOnlyRoundOff) {
  sph::Config c = sph::default_config();
  sph::Config c0 = c;
  c0.run.neighbor_skin = 0.0;
  sph::Simulation<TypeParam> a = start<TypeParam>(c, 5), b = start<TypeParam>(c0, 5);
  for (int step = 0; step < 200; ++step) {
    a.step();
    b.step();
  }
  EXPECT_EQ(b.list_builds(), 201);  // every step and prepare()
  EXPECT_LT(a.list_builds(), 40);
  const double s = a.derived().s, u = c.shear.shear_rate * a.derived().L;
  EXPECT_LT(max_abs_diff(a.positions(), b.positions()), 1e-11 * s);
  EXPECT_LT(max_abs_diff(a.velocities(), b.velocities()), 1e-11 * u);
}

TEST(NeighborSkin, RebuildBoundUsesTheShearNorm) {
  // ||A^-1|| of the simple shear A = [[1, 0], [e, 1]] from its 2x2 singular values, against the formula.
  for (double e : {0.0, 1e-3, 0.1, 0.5, 2.0}) {
    const double t = 2.0 + e * e;  // trace of A^T A
    const double smax = std::sqrt(0.5 * (t + std::sqrt(t * t - 4.0)));
    const double bound = 0.5 * (e + std::sqrt(e * e + 4.0));
    EXPECT_NEAR(smax, bound, 1e-12 * bound) << e;
    // Exactly at the bound the list is no longer trusted; just inside it is.
    const double D = 0.01, cutoff = 2.0;
    const double range = bound * (cutoff + 2.0 * D);
    EXPECT_FALSE(sph::needs_rebuild(cutoff, range * (1 + 1e-12), e, D));
    EXPECT_TRUE(sph::needs_rebuild(cutoff, range * (1 - 1e-12), e, D));
  }
  EXPECT_TRUE(sph::needs_rebuild(2.0, 2.6, 0.0, 0.31));
  EXPECT_FALSE(sph::needs_rebuild(2.0, 2.6, 0.0, 0.29));
  // Strain alone: ||A^-1|| = 1.344 at |e| = 0.6 (2.69 > 2.6), 1.167 at 0.31 (2.33 < 2.6); either sign.
  EXPECT_TRUE(sph::needs_rebuild(2.0, 2.6, -0.6, 0.0));
  EXPECT_TRUE(sph::needs_rebuild(2.0, 2.6, 0.6, 0.0));
  EXPECT_FALSE(sph::needs_rebuild(2.0, 2.6, -0.31, 0.0));
}

TEST(RunEnsemble, MembersWriteTheirOwnFilesAndFailAlone) {
  const fs::path dir = fs::temp_directory_path() / "sphshear-tests" / "run-ensemble";
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::vector<sph::Config> configs;
  for (int k = 0; k < 3; ++k) {
    sph::Config c = sph::default_config();
    c.packing.start = "lattice";  // the perfect lattice needs no packing
    c.shear.total_strain = 0.5 + 0.25 * k;  // 100, 150, 200 steps: members finish at different times
    c.output.sample_every = 2;              // 25 or more samples in the averaging window
    c.fluid.B = 400.0 * (k + 1);
    c.output.file = (dir / ("m" + std::to_string(k) + ".h5")).string();
    configs.push_back(c);
  }
  sph::RunOptions options;
  options.progress = sph::ProgressMode::None;
  const std::vector<sph::MemberOutcome> out = sph::run_ensemble_default(configs, options);
  ASSERT_EQ(out.size(), 3u);
  for (int k = 0; k < 3; ++k) {
    SCOPED_TRACE(k);
    ASSERT_TRUE(out[k].ok) << out[k].error;
    EXPECT_EQ(out[k].summary.steps, sph::derive(configs[k]).n_steps);
    EXPECT_TRUE(sph::validate_run_file(configs[k].output.file, true).empty());
  }
  // Each member's results equal the same run alone (samples agree to round-off of the stress reduction).
  sph::Config c1 = configs[1];
  c1.output.file = (dir / "alone.h5").string();
  const sph::RunSummary alone = sph::run_case_default(c1, options);
  const double scale = std::fabs(alone.results.S_diss.value);
  EXPECT_NEAR(out[1].summary.results.S_diss.value, alone.results.S_diss.value, 1e-10 * scale);
  EXPECT_NEAR(out[1].summary.results.P_tot.value, alone.results.P_tot.value, 1e-10 * std::fabs(alone.results.P_tot.value) + 1e-12);

  // A NaN in member 0 stops member 0 only (the second run replaces the members' files of the first).
  options.inject_nan_at_step = 30;
  options.overwrite = true;
  const std::vector<sph::MemberOutcome> bad = sph::run_ensemble_default(configs, options);
  EXPECT_FALSE(bad[0].ok);
  EXPECT_EQ(bad[0].exit_code, 6);
  EXPECT_NE(bad[0].error.find("non-finite"), std::string::npos) << bad[0].error;
  EXPECT_TRUE(bad[1].ok) << bad[1].error;
  EXPECT_TRUE(bad[2].ok) << bad[2].error;
  EXPECT_EQ(sph::read_status(configs[0].output.file).rfind("failed", 0), 0u);
  EXPECT_EQ(sph::read_status(configs[2].output.file), "complete");
}

TEST(RunEnsemble, CommandRefusesMembersSharingAnOutputFile) {
  const fs::path dir = fs::temp_directory_path() / "sphshear-tests" / "ensemble-cli";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string input = (dir / "a.toml").string();
  {
    std::FILE* f = std::fopen(input.c_str(), "w");
    ASSERT_NE(f, nullptr);
    std::fputs("[output]\nfile = \"same.h5\"\n", f);
    std::fclose(f);
  }
  const std::string exe = std::string(SPHSHEAR_BINARY_DIR) + "/sphshear";
  const std::string cmd = "cd '" + dir.string() + "' && '" + exe + "' ensemble a.toml a.toml --progress none 2>&1";
  std::FILE* pipe = popen(cmd.c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  std::string out;
  char buf[512];
  while (std::fgets(buf, sizeof buf, pipe)) out += buf;
  const int status = pclose(pipe);
  EXPECT_EQ(WEXITSTATUS(status), 2) << out;
  EXPECT_NE(out.find("both write output.file = 'same.h5'"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(dir / "same.h5"));
}

}  // namespace
