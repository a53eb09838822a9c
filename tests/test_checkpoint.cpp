// Checkpoints and resume: a member put back into a state taken from the engine continues with the same bits
// as the uninterrupted run (its lists made again from the recorded positions), whatever the moment of the
// state (just after a rebuild, after a filter, between them), with full and half lists and row blocks.
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "backends.hpp"
#include "config.hpp"
#include "ensemble.hpp"
#include "simulation.hpp"

namespace {

template <class E>
class Checkpoint : public ::testing::Test {};
TYPED_TEST_SUITE(Checkpoint, sph::test::Backends, sph::test::BackendName);

// Two members under strong shear (lists rebuilt and filtered every few steps), from perturbed lattices.
std::vector<sph::Config> members(const std::string& pair_list) {
  std::vector<sph::Config> out;
  const double rate[2] = {5000.0, 2000.0}, eta0[2] = {1.0, 0.1};
  for (int k = 0; k < 2; ++k) {
    sph::Config c = sph::default_config();
    c.fluid.B = 1.0e3;
    c.fluid.eta0 = eta0[k];
    c.shear.shear_rate = rate[k];
    c.run.pair_list = pair_list;
    out.push_back(c);
  }
  return out;
}

template <class Engine>
void start(Engine& ens) {
  using E = typename Engine::execution_space;
  for (int k = 0; k < ens.size(); ++k) {
    sph::Simulation<E> sim(ens.config(k));
    sim.perturb(0.2, 30 + k);
    sim.set_streaming_velocity();
    ens.set_state(k, sim.positions(), sim.velocities());
  }
  ens.prepare();
}

// Runs `steps` steps without a stop, and again with a stop after each step in `stops`: a new engine put back
// into the state taken there. Every field of every member must come out equal, bit for bit.
template <class Engine>
void expect_resume_bitwise(const std::string& pair_list, int steps, const std::vector<int>& stops) {
  const std::vector<sph::Config> configs = members(pair_list);
  Engine whole(configs);
  start(whole);
  for (int s = 0; s < steps; ++s) whole.step();
  for (int k = 0; k < 2; ++k) {
    ASSERT_GT(whole.list_builds(k), 3) << "the case must rebuild its lists";
    ASSERT_GT(whole.pair_list_filters(k), whole.list_builds(k)) << "and filter them between the builds";
  }

  auto engine = std::make_unique<Engine>(configs);
  start(*engine);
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

#ifdef SPHSHEAR_HAS_DEVICE_EMULATION
// The device paths (full lists, the devices' layout: src/device_emulation.hpp), on the host.
TEST(CheckpointDevicePaths, ResumedMembersContinueBitwise) {
  expect_resume_bitwise<sph::Ensemble<Kokkos::Serial, sph::EmulatedDeviceSpace>>("auto", 300, stop_steps());
}
#endif

// The control: the same stops with only the positions and velocities carried over (lists and accelerations
// made new by prepare(), as a restart from a snapshot would) do not give the same bits, so the test above
// can tell.
TYPED_TEST(Checkpoint, PositionsAndVelocitiesAloneDoNotContinueBitwise) {
  const std::vector<sph::Config> configs = members("auto");
  sph::Ensemble<TypeParam> whole(configs), cut(configs);
  start(whole);
  start(cut);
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
  const std::vector<sph::Config> configs = members("auto");
  sph::Ensemble<TypeParam> ens(configs);
  start(ens);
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

}  // namespace
