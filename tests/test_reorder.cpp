// Particles reordered by cells (run.reorder): the order in memory is a permutation that moves at every
// kReorderBuilds-th build of the stored list, every host-side view stays by particle, and the trajectory is
// the one without reordering up to round-off (the order of the sums); on the emulated device, "auto"
// reorders, on the host it does not.
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "io/config.hpp"
#include "engine/device_emulation.hpp"
#include "engine/ensemble.hpp"
#include "engine/simulation.hpp"
#include "test_util.hpp"

namespace {

sph::Config sheared(const std::string& reorder, const std::string& pair_list) {
  sph::Config c = sph::default_config();
  c.fluid.B = 1.0e3;
  c.shear.shear_rate = 5000.0;  // lists rebuilt every few steps
  c.run.reorder = reorder;
  c.run.pair_list = pair_list;
  return c;
}

using sph::test::start_perturbed;

double max_rel(const std::vector<double>& a, const std::vector<double>& b) {
  double scale = 0.0, worst = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    scale = std::max(scale, std::fabs(b[i]));
    worst = std::max(worst, std::fabs(a[i] - b[i]));
  }
  return worst / scale;
}

template <class Engine>
void expect_same_to_round_off(const std::string& reorder, const std::string& pair_list) {
  Engine moved({sheared(reorder, pair_list)}), fixed({sheared("never", pair_list)});
  ASSERT_TRUE(moved.reorders(0));
  ASSERT_FALSE(fixed.reorders(0));
  start_perturbed(moved, 5);
  start_perturbed(fixed, 5);
  bool ever_moved = false;
  for (int s = 0; s < 150; ++s) {
    moved.step();
    fixed.step();
    const std::vector<int> order = moved.particle_order(0);
    std::vector<int> sorted = order;
    std::sort(sorted.begin(), sorted.end());
    for (int i = 0; i < static_cast<int>(sorted.size()); ++i) ASSERT_EQ(sorted[i], i) << "not a permutation";
    for (int i = 0; i < static_cast<int>(order.size()); ++i) ever_moved = ever_moved || order[i] != i;
  }
  ASSERT_GE(moved.list_builds(0), sph::kReorderBuilds + 1) << "the case must reach a reordering";
  EXPECT_TRUE(ever_moved);
  EXPECT_EQ(moved.list_builds(0), fixed.list_builds(0));
  // By particle, the two agree to round-off after 150 steps (the sums in another order).
  EXPECT_LT(max_rel(moved.positions(0), fixed.positions(0)), 1e-12);
  EXPECT_LT(max_rel(moved.velocities(0), fixed.velocities(0)), 1e-9);
  EXPECT_LT(max_rel(moved.densities(0), fixed.densities(0)), 1e-11);
  const sph::StateSums a = moved.sums(0), b = fixed.sums(0);
  for (int q = 0; q < 9; ++q) {
    EXPECT_NEAR(a.dissipative.t[q], b.dissipative.t[q], 1e-9 * std::fabs(b.dissipative.t[1]) + 1e-300) << q;
    EXPECT_NEAR(a.potential.t[q], b.potential.t[q], 1e-9 * std::fabs(b.potential.t[0]) + 1e-300) << q;
  }
  // The neighbour sets by particle are the same sets.
  EXPECT_EQ(moved.current_neighbor_sets(0), fixed.current_neighbor_sets(0));
}

}  // namespace

TEST(Reorder, ByCellsGivesTheSameTrajectoryToRoundOffHalfList) {
  expect_same_to_round_off<sph::Ensemble<Kokkos::Serial>>("cells", "half");
}

TEST(Reorder, ByCellsGivesTheSameTrajectoryToRoundOffFullList) {
  expect_same_to_round_off<sph::Ensemble<Kokkos::Serial>>("cells", "full");
}

TEST(Reorder, AutoIsNeverOnTheHost) {
  const sph::Ensemble<Kokkos::Serial> e({sheared("auto", "auto")});
  EXPECT_FALSE(e.reorders(0));
  EXPECT_FALSE(sph::uses_reorder(sheared("auto", "auto"), true));
  EXPECT_TRUE(sph::uses_reorder(sheared("auto", "auto"), false));
  EXPECT_TRUE(sph::uses_reorder(sheared("cells", "auto"), true));
  EXPECT_FALSE(sph::uses_reorder(sheared("never", "auto"), false));
}

#ifdef SPHSHEAR_HAS_DEVICE_EMULATION
TEST(Reorder, AutoReordersOnTheEmulatedDevice) {
  expect_same_to_round_off<sph::Ensemble<Kokkos::Serial, sph::EmulatedDeviceSpace>>("auto", "auto");
}
#endif

TEST(Reorder, ABadValueIsAnInputError) {
  sph::Config c = sph::default_config();
  c.run.reorder = "morton";
  try {
    sph::validate(c);
    FAIL() << "run.reorder = morton was accepted";
  } catch (const sph::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("run.reorder"), std::string::npos) << e.what();
  }
}
