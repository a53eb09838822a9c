// The device-resident step (Ensemble::advance) on the emulated device (src/engine/device_emulation.hpp): the same bits
// as the host-driven step() in a loop, for full and half lists and members that differ in every parameter;
// the host's completion of a step whose stored list overflowed; and, through Kokkos' tool callbacks
// (src/engine/kernel_events.hpp), the launches, copies and fences of a step: 9 launches with full lists and 11 with
// half lists, no copy and no fence between the host's looks, which cost one copy and one fence each (fences
// counted on Kokkos 4; Kokkos 3.4 reports none of an instance).
#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "io/config.hpp"
#include "engine/device_emulation.hpp"
#include "engine/ensemble.hpp"
#include "engine/kernel_events.hpp"
#include "engine/simulation.hpp"
#include "test_util.hpp"

#ifdef SPHSHEAR_HAS_DEVICE_EMULATION

namespace {

using Device = sph::Ensemble<Kokkos::Serial, sph::EmulatedDeviceSpace>;

using sph::test::sheared_members;
using sph::test::start_perturbed;

// `steps` steps of step() against advance() to targets every `chunk` steps (as a run advances from sample to
// sample), with the host's look every `check` steps: every field and counter equal, bit for bit.
void expect_host_driven_bits(const std::string& pair_list, int count, int steps, int chunk, int check,
                             int overflow_limit = 0) {
  Device driven(sheared_members(count, pair_list)), resident(sheared_members(count, pair_list));
  start_perturbed(driven, 21);
  start_perturbed(resident, 21);
  ASSERT_TRUE(resident.resident_steps_apply());
  resident.set_check_every(check);
  resident.set_resident_overflow_limit(overflow_limit);
  for (int s = 0; s < steps; ++s) driven.step();
  for (int done = 0; done < steps; done += chunk) {
    std::vector<std::int64_t> target;
    for (int k = 0; k < count; ++k) target.push_back(resident.step_count(k) + std::min(chunk, steps - done));
    resident.advance(target);
    for (int k = 0; k < count; ++k) ASSERT_EQ(resident.step_count(k), target[k]);
  }
  // Each stretch takes as many resident steps as its steps, unless a member had to wait for the host.
  if (overflow_limit == 0)
    EXPECT_EQ(resident.resident_steps(), steps);
  else
    EXPECT_GT(resident.resident_steps(), steps);
  for (int k = 0; k < count; ++k) {
    SCOPED_TRACE(k);
    ASSERT_GT(driven.list_builds(k), 3) << "the case must rebuild its lists";
    EXPECT_EQ(resident.list_builds(k), driven.list_builds(k));
    EXPECT_EQ(resident.pair_list_filters(k), driven.pair_list_filters(k));
    EXPECT_EQ(resident.positions(k), driven.positions(k));
    EXPECT_EQ(resident.velocities(k), driven.velocities(k));
    EXPECT_EQ(resident.accelerations(k), driven.accelerations(k));
    EXPECT_EQ(resident.densities(k), driven.densities(k));
    const sph::StateSums a = resident.sums(k), b = driven.sums(k);
    for (int q = 0; q < 9; ++q) {
      EXPECT_EQ(a.dissipative.t[q], b.dissipative.t[q]);
      EXPECT_EQ(a.potential.t[q], b.potential.t[q]);
    }
  }
  // Going on with step() after advance(): the records are the host's again.
  for (int s = 0; s < 7; ++s) {
    driven.step();
    resident.step();
  }
  for (int k = 0; k < count; ++k) EXPECT_EQ(resident.positions(k), driven.positions(k)) << k;
}

}  // namespace

TEST(ResidentSteps, GiveTheHostDrivenBitsFullLists) { expect_host_driven_bits("full", 3, 300, 10, 4); }
TEST(ResidentSteps, GiveTheHostDrivenBitsHalfLists) { expect_host_driven_bits("half", 3, 300, 10, 4); }
TEST(ResidentSteps, GiveTheHostDrivenBitsWithLongStretches) { expect_host_driven_bits("full", 2, 300, 150, 64); }
// Every resident build "overflows" (rows of more than 10 entries): the host completes each such step.
TEST(ResidentSteps, AnOverflowedBuildIsCompletedByTheHost) { expect_host_driven_bits("full", 3, 200, 10, 3, 10); }

TEST(ResidentSteps, StepsMakeNineOrElevenLaunchesAndNoCopyOrFence) {
  for (const std::string pair_list : {"full", "half"}) {
    SCOPED_TRACE(pair_list);
    Device e(sheared_members(2, pair_list));
    start_perturbed(e, 21);
    e.set_check_every(50);
    // One stretch of 50 steps and one of 200: each stretch costs the same copies and fences around it, and
    // each look the same; the steps themselves none.
    auto measure = [&](int steps) {
      std::vector<std::int64_t> target = {e.step_count(0) + steps, e.step_count(1) + steps};
      const std::int64_t checks = e.resident_checks();
      sph::KernelEventCounter counter;
      e.advance(target);
      sph::KernelEvents ev = counter.events();
      ev.fences -= ev.by_name["fence Kokkos::Tools::invoke_kokkosp_callback: Kokkos Profile Tool Fence"];
      return std::make_pair(ev, e.resident_checks() - checks);
    };
    const auto [short_run, short_checks] = measure(50);
    const auto [long_run, long_checks] = measure(200);
    ASSERT_EQ(short_checks, 1);
    ASSERT_EQ(long_checks, 4);
    const int per_step = pair_list == "full" ? 9 : 11;
    // The first stretch also gives the pair list the stored list's room (one launch, once).
    EXPECT_GE(short_run.launches, 50 * per_step);
    EXPECT_LE(short_run.launches, 50 * per_step + 1);
    EXPECT_EQ(long_run.launches, 200 * per_step);
    // A stretch: the records out and the task list (two copies, a fence), each look one copy and one fence
    // (the records back), the records out again in the host's form at the end (one copy). Nothing per step.
    EXPECT_EQ(short_run.copies, 3 + 1);
    EXPECT_EQ(long_run.copies, 3 + 4);
#if KOKKOS_VERSION >= 40000
    EXPECT_EQ(short_run.fences, 1 + 1);
    EXPECT_EQ(long_run.fences, 1 + 4);
#else
    // Kokkos 3.4 reports no event for a fence of an execution space instance (exec.fence()), the only fences
    // these steps make; the Kokkos 4 builds count them.
    EXPECT_EQ(long_run.fences, 0);
#endif
    std::printf("[resident] %s lists: %lld launches, %lld copies, %lld fences for 50 steps (1 look); %lld, %lld, "
                "%lld for 200 (4 looks)\n",
                pair_list.c_str(), static_cast<long long>(short_run.launches),
                static_cast<long long>(short_run.copies), static_cast<long long>(short_run.fences),
                static_cast<long long>(long_run.launches), static_cast<long long>(long_run.copies),
                static_cast<long long>(long_run.fences));
  }
}

TEST(ResidentSteps, TheHostKeepsItsOwnStep) {
  sph::Ensemble<Kokkos::Serial> host(sheared_members(1, "auto"));
  EXPECT_FALSE(host.resident_steps_apply());
  start_perturbed(host, 21);
  host.advance({25});
  EXPECT_EQ(host.step_count(0), 25);
  EXPECT_EQ(host.resident_steps(), 0);
  EXPECT_THROW(host.advance({1, 2}), std::invalid_argument);
  EXPECT_THROW(host.set_check_every(0), std::invalid_argument);
}

#endif
