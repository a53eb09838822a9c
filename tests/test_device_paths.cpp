// The engine's device paths, run on the host through the emulated device (src/engine/device_emulation.hpp):
// Ensemble<Serial, EmulatedDeviceSpace> keeps its fields and lists in the devices' layout (LayoutLeft) and takes
// the paths that a CUDA or HIP build takes (full lists, or half lists with the atomic scatter; the pair
// vectors recomputed in the force pass; the single pair loops; the device branch of the kick; no step in one
// launch; team reductions for several members). Each test runs the same state through the host engine
// (Ensemble<Serial>) with the same kind of list and compares: the trajectory to the bit where the two perform
// the same operations in the same order, the stress sums, whose host form adds in vector lanes, within
// round-off.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "backends.hpp"

#include "io/config.hpp"
#include "engine/device_emulation.hpp"
#include "engine/ensemble.hpp"
#include "test_util.hpp"
#include "engine/simulation.hpp"

#ifdef SPHSHEAR_HAS_DEVICE_EMULATION

namespace {

using Host = sph::Ensemble<Kokkos::Serial>;
using Device = sph::Ensemble<Kokkos::Serial, sph::EmulatedDeviceSpace>;
using sph::test::max_abs_diff;

static_assert(std::is_same<Device::memory_space, sph::EmulatedDeviceSpace>::value, "the emulated engine's space");
static_assert(std::is_same<decltype(std::declval<Device>().fields().x)::array_layout, Kokkos::LayoutLeft>::value,
              "the emulated device keeps its vectors as the GPUs do (LayoutLeft)");
static_assert(std::is_same<decltype(std::declval<Host>().fields().x)::array_layout, Kokkos::LayoutRight>::value,
              "the host keeps its vectors row by row (LayoutRight)");

using sph::test::max_abs;
using sph::test::sheared_members;

// Member k's start: the lattice perturbed by 0.2 s with seed 11 + k, the streaming velocity, and the
// Lees–Edwards offset of step 37 (a shifted seam from the first step on).
template <class Engine>
void set_start(Engine& e, const sph::Config& c, int k) {
  sph::Simulation<Kokkos::Serial> sim(c);
  sim.perturb(0.2, 11 + static_cast<unsigned>(k));
  sim.set_streaming_velocity();
  e.set_state(k, sim.positions(), sim.velocities());
  e.set_step(k, 37);
}

template <class Engine>
Engine started(const std::vector<sph::Config>& configs, const sph::EngineOptions& options = sph::EngineOptions()) {
  Engine e(configs, sph::Boundary::LeesEdwards, typename Engine::execution_space(), options);
  for (int k = 0; k < e.size(); ++k) set_start(e, configs[k], k);
  e.prepare();
  return e;
}

// The largest difference between the stress sums of the two engines, relative to the largest entry of each
// tensor (round-off of sums of a few 1e4 terms of both signs).
double relative_sums_difference(const sph::StateSums& a, const sph::StateSums& b) {
  double worst = 0.0;
  const sph::Tensor3* ta[3] = {&a.kinetic, &a.potential, &a.dissipative};
  const sph::Tensor3* tb[3] = {&b.kinetic, &b.potential, &b.dissipative};
  for (int t = 0; t < 3; ++t) {
    double scale = 0.0;
    for (int c = 0; c < 9; ++c) scale = std::max(scale, std::fabs(ta[t]->t[c]));
    for (int c = 0; c < 9; ++c) worst = std::max(worst, std::fabs(ta[t]->t[c] - tb[t]->t[c]) / scale);
  }
  const double scalars_a[4] = {a.density, a.pressure, a.kinetic_energy_peculiar, a.dissipation};
  const double scalars_b[4] = {b.density, b.pressure, b.kinetic_energy_peculiar, b.dissipation};
  for (int s = 0; s < 4; ++s) worst = std::max(worst, std::fabs(scalars_a[s] - scalars_b[s]) / std::fabs(scalars_a[s]));
  return worst;
}

struct Comparison {
  double x = 0.0, v = 0.0, rho = 0.0, a = 0.0;  // largest differences, relative to the largest value
  double sums = 0.0;                            // relative_sums_difference, the largest over the checks
  double snapshot_x = 0.0, snapshot_rho = 0.0;  // the last state's snapshot
  double snapshot_a = 0.0;                      // a snapshot's accelerations (of x and v, not of the predictor)
  std::int64_t builds = 0, filters = 0;         // of the emulated device's member 0
};

// Both engines from the same start for `steps` steps; the state compared every 10 steps.
template <class DeviceEngine = Device>
Comparison compare_engines(const std::vector<sph::Config>& configs, int steps) {
  // The pair geometry recomputed on both sides, as on devices.
  sph::EngineOptions recompute;
  recompute.pair_geometry = sph::PairGeometry::Recompute;
  Host host = started<Host>(configs, recompute);
  DeviceEngine device = started<DeviceEngine>(configs, recompute);
  Comparison c;
  for (int s = 0; s <= steps; ++s) {
    if (s > 0) {
      host.step();
      device.step();
    }
    if (s % 10 != 0) continue;
    for (int k = 0; k < host.size(); ++k) {
      const std::vector<double> xh = host.positions(k), vh = host.velocities(k), rh = host.densities(k),
                                ah = host.accelerations(k);
      c.x = std::max(c.x, max_abs_diff(xh, device.positions(k)) / max_abs(xh));
      c.v = std::max(c.v, max_abs_diff(vh, device.velocities(k)) / max_abs(vh));
      c.rho = std::max(c.rho, max_abs_diff(rh, device.densities(k)) / max_abs(rh));
      c.a = std::max(c.a, max_abs_diff(ah, device.accelerations(k)) / max_abs(ah));
    }
    const std::vector<int> all = [&] {
      std::vector<int> m(host.size());
      for (int k = 0; k < host.size(); ++k) m[k] = k;
      return m;
    }();
    const std::vector<sph::StateSums> sh = host.sums(all), sd = device.sums(all);
    for (int k = 0; k < host.size(); ++k) c.sums = std::max(c.sums, relative_sums_difference(sh[k], sd[k]));
  }
  for (int k = 0; k < host.size(); ++k) {
    const sph::Snapshot sh = host.snapshot(k), sd = device.snapshot(k);
    EXPECT_EQ(sh.step, sd.step);
    c.snapshot_x = std::max(c.snapshot_x, max_abs_diff(sh.position, sd.position) / max_abs(sh.position));
    c.snapshot_rho = std::max(c.snapshot_rho, max_abs_diff(sh.density, sd.density) / max_abs(sh.density));
    c.snapshot_a =
        std::max(c.snapshot_a, max_abs_diff(sh.acceleration, sd.acceleration) / max_abs(sh.acceleration));
  }
  c.builds = device.list_builds(0);
  c.filters = device.pair_list_filters(0);
  return c;
}

void expect_same_bits(const Comparison& c) {
  EXPECT_EQ(c.snapshot_x, 0.0);
  EXPECT_EQ(c.snapshot_rho, 0.0);
  EXPECT_EQ(c.snapshot_a, 0.0);
  EXPECT_EQ(c.x, 0.0);
  EXPECT_EQ(c.v, 0.0);
  EXPECT_EQ(c.rho, 0.0);
  EXPECT_EQ(c.a, 0.0);
}

// Full lists, the devices' default: the host's vectorised rows must give the single loops' bits (the pair
// geometry recomputed on both sides, as on devices), so the trajectories agree to the bit, across rebuilds
// of the stored list and filters of the pair list. (A change of 1e-15 in the first kernel value of each
// density row of the device loop fails this; so does a device kick that forgets the filter's displacement,
// or a device stress loop with a weight of 0.4999 for 0.5: all three tried.)
TEST(DevicePaths, FullListsGiveTheHostsBits) {
  const Comparison c = compare_engines(sheared_members(1, "full"), 120);
  EXPECT_GE(c.builds, 3) << "the run should cross rebuilds of the stored list";
  EXPECT_GE(c.filters, 3) << "the run should cross filters of the pair list";
  expect_same_bits(c);
  EXPECT_LT(c.sums, 1e-12);
}

// Half lists: the devices' atomic scatter against the host's copy of the sums (on Serial both add in the
// same order).
TEST(DevicePaths, AtomicHalfListsGiveTheHostsBits) {
  const Comparison c = compare_engines(sheared_members(1, "half"), 120);
  EXPECT_GE(c.builds, 3);
  expect_same_bits(c);
  EXPECT_LT(c.sums, 1e-12);
}

// Three members, each with its own time step, shear rate and offset: the batched launches, and the team
// reductions of a sample, on the device paths.
TEST(DevicePaths, ThreeMembersGiveTheHostsBits) {
  const Comparison c = compare_engines(sheared_members(3, "full"), 60);
  expect_same_bits(c);
  EXPECT_LT(c.sums, 1e-12);
}

// Left to itself (run.pair_list = "auto", EngineOptions::pair_geometry = Auto) the emulated device takes the devices'
// choices: full lists, pair vectors recomputed in the force pass; the host keeps the geometry at this size.
TEST(DevicePaths, TheEmulatedDeviceChoosesAsADevice) {
  const std::vector<sph::Config> configs = sheared_members(1, "auto");
  Device device = started<Device>(configs);
  Host host = started<Host>(configs);
  EXPECT_FALSE(device.keeps_pair_geometry());
  EXPECT_TRUE(host.keeps_pair_geometry());
  EXPECT_FALSE(device.half_lists());
  EXPECT_TRUE(host.half_lists());
  device.step();
  EXPECT_EQ(device.one_launch_steps(), 0) << "the step in one launch is the host's";
}

#ifdef KOKKOS_ENABLE_OPENMP
// The emulated device on OpenMP's threads (two in the suite's second run), against the host engine on Serial.
template <class E>
class DevicePathsThreaded : public ::testing::Test {};
TYPED_TEST_SUITE(DevicePathsThreaded, sph::test::ThreadedBackends, sph::test::BackendName);
using DeviceOpenMP = sph::Ensemble<Kokkos::OpenMP, sph::EmulatedDeviceSpaceOpenMP>;

// Full lists: each row is summed by one thread in entry order, whatever the threads, so the host's bits.
TYPED_TEST(DevicePathsThreaded, FullListsGiveTheHostsBits) {
  const Comparison c = compare_engines<DeviceOpenMP>(sheared_members(1, "full"), 120);
  expect_same_bits(c);
  EXPECT_LT(c.sums, 1e-12);
}

// Half lists: with several threads, the atomic scatter's additions into a particle's sums come in any order,
// so the trajectory differs from the host's at round-off, grown over the steps; a lost addition (a scatter that
// is not atomic) would change a density by a whole kernel value, about 1e-2 of it. Bounds: 1e-12 relative in
// positions, velocities and densities, 1e-9 in accelerations (differences of large terms), after 120 steps
// (seen on 2 threads: 2e-16, 5e-16, 8e-16 and 4e-13).
TYPED_TEST(DevicePathsThreaded, AtomicHalfListsMatchTheHost) {
  const Comparison c = compare_engines<DeviceOpenMP>(sheared_members(1, "half"), 120);
  std::printf("emulated device, %d threads, half lists: relative differences x %.3g v %.3g rho %.3g a %.3g "
              "(snapshot %.3g) sums %.3g\n",
              Kokkos::OpenMP().concurrency(), c.x, c.v, c.rho, c.a, c.snapshot_a, c.sums);
  if (Kokkos::OpenMP().concurrency() == 1) {
    expect_same_bits(c);
  } else {
    EXPECT_LT(std::max(c.x, c.snapshot_x), 1e-12);
    EXPECT_LT(c.v, 1e-12);
    EXPECT_LT(std::max(c.rho, c.snapshot_rho), 1e-12);
    EXPECT_LT(std::max(c.a, c.snapshot_a), 1e-9);
  }
  EXPECT_LT(c.sums, 1e-10);
}
#endif

}  // namespace

#endif  // SPHSHEAR_HAS_DEVICE_EMULATION
