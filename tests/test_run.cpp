// Whole runs through run_case: the embedded default to strain 50 with a schema-valid run file, the step
// limit, and safe stops on a non-finite state and on SIGINT that keep what was written.
#include <cmath>
#include <filesystem>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include "io/config.hpp"
#include "engine/run.hpp"
#include "io/run_file.hpp"
#include "test_util.hpp"

namespace {

using sph::test::temp_file;

TEST(Run, EmbeddedDefaultFromThePerfectLatticeToStrain50) {
  // The embedded default case from the perfect lattice (packing.start = "lattice", perturbation 0), which
  // the shear keeps a lattice: the reference state of no implicit viscosity.
  sph::Config c = sph::default_config();
  c.packing.start = "lattice";
  c.output.file = temp_file("default-lattice.h5");
  sph::RunOptions options;
  options.progress = sph::ProgressMode::None;
  const sph::RunSummary r = sph::run_case_default(c, options);
  EXPECT_EQ(r.steps, 10000);
  EXPECT_DOUBLE_EQ(r.derived.dt, 5e-6);
  // Averages over strain 25..50, sampled every 10 steps: 501 samples.
  EXPECT_EQ(r.results.n_samples_averaged, 501);
  EXPECT_DOUBLE_EQ(r.results.averaging_start_strain, 25.0);
  // The perfect lattice does not pack; its resting pressure is that of rho/rho0 = 0.99997247.
  EXPECT_EQ(r.packing.steps, 0);
  EXPECT_NEAR(r.packing.resting_density_mean / c.fluid.rho0, 0.99997247, 5e-9);
  EXPECT_LT(r.packing.resting_pressure, 0.0);
  // The sheared lattice: the dissipative stress carries the shear stress (within 5 % of eta0 shear_rate at
  // this low pressure), the lattice keeps kinetic and potential shear stress at round-off, and the density
  // rises slightly above the resting one.
  const double sigma_shear = c.shear.shear_rate * c.fluid.eta0;
  EXPECT_NEAR(r.results.S_diss.value / sigma_shear, 1.0, 0.05);
  EXPECT_LT(std::fabs(r.results.S_kin.value), 1e-12 * sigma_shear);
  EXPECT_LT(std::fabs(r.results.S_pot.value), 1e-6 * sigma_shear);
  EXPECT_GT(r.results.P_tot.value, 0.0);
  EXPECT_GT(r.results.S_diss.stderr_, 0.0);
  EXPECT_TRUE(std::isfinite(r.results.I.value));
  // The file: complete, valid, with the same results.
  const auto problems = sph::validate_run_file(c.output.file, true);
  for (const auto& p : problems) ADD_FAILURE() << p;
  EXPECT_EQ(sph::read_status(c.output.file), "complete");
  const sph::Results stored = sph::read_results(c.output.file);
  EXPECT_EQ(stored.S_diss.value, r.results.S_diss.value);
  EXPECT_EQ(stored.P_tot.stderr_, r.results.P_tot.stderr_);
  const auto samples = sph::read_timeseries(c.output.file);
  EXPECT_EQ(samples.size(), 1001u);
  // The row blocks of the run's half lists are recorded with every sample; a lone run keeps its own: one
  // on one thread, one per thread on two (docs/physics.md §4).
  ASSERT_FALSE(samples.empty());
  for (const auto& s : samples) EXPECT_EQ(s.row_blocks, samples.front().row_blocks);
  EXPECT_GE(samples.front().row_blocks, 1);
  if (r.execution_space.find("(1 thread)") != std::string::npos) {
    EXPECT_EQ(samples.front().row_blocks, 1);
  }
  if (r.execution_space.rfind("OpenMP (2 threads)", 0) == 0) {
    EXPECT_EQ(samples.front().row_blocks, 2);
  }
  const auto steps = sph::read_snapshot_steps(c.output.file);
  ASSERT_EQ(steps.size(), 2u);
  EXPECT_EQ(steps.front(), 0);
  EXPECT_EQ(steps.back(), 10000);
  this->RecordProperty("microseconds_per_step", std::to_string(r.microseconds_per_step));
}

TEST(Run, EmbeddedDefaultMeasuresImplicitViscosities) {
  // The embedded default as README's main job runs it: packed random start, strain 50. The initial-state
  // study (docs/initial-state.md, class A, random start, seeds 1-5, window 25..50) measured S_diss/Sigma_shear
  // - 1 from -0.0574 to -0.0524, S_pot/Sigma_shear 0.0507-0.0541, S_kin/Sigma_shear 9.0e-5-1.0e-4 and
  // P_tot/Sigma_stiff 0.0284-0.0290, all stationary and disordered. The bounds below are those ranges widened
  // by five of the runs' standard errors (about 0.0015, 0.0008, 6e-6 and 2e-4): the run's last bits depend on
  // its row blocks (thread count), and the sheared state is chaotic, so only its statistics are fixed.
  sph::Config c = sph::default_config();
  EXPECT_EQ(c.packing.start, "random");
  c.output.file = temp_file("default-random.h5");
  sph::RunOptions options;
  options.progress = sph::ProgressMode::None;
  const sph::RunSummary r = sph::run_case_default(c, options);
  const sph::Derived& d = r.derived;
  EXPECT_TRUE(r.packing.converged);
  EXPECT_GT(r.packing.steps, 1000);
  EXPECT_NEAR(r.results.S_diss.value / d.Sigma_shear - 1.0, -0.055, 0.0025 + 5 * 0.0015);
  EXPECT_NEAR(r.results.S_pot.value / d.Sigma_shear, 0.0524, 0.0017 + 5 * 0.0008);
  EXPECT_GT(r.results.S_kin.value / d.Sigma_shear, 9.0e-5 - 5 * 6e-6);
  EXPECT_LT(r.results.S_kin.value / d.Sigma_shear, 1.0e-4 + 5 * 6e-6);
  EXPECT_NEAR(r.results.P_tot.value / d.Sigma_stiff, 0.0287, 0.0003 + 5 * 2e-4);
  // Stationary over its window, and disordered from start to end.
  EXPECT_LE(r.results.max_abs_drift, sph::kDriftLimit);
  EXPECT_EQ(r.results.arrangement, "disordered");
  EXPECT_LT(r.results.layer_order, 0.2);
  EXPECT_LT(r.results.Q6_global, 0.1);
  EXPECT_GE(r.results.n_structure_averaged, 10);
  const sph::StructureSeries st = sph::read_structure(c.output.file);
  ASSERT_EQ(st.step.size(), 21u);  // the packed start and every 500 steps (20 per run)
  EXPECT_EQ(st.step.front(), 0);
  EXPECT_EQ(st.step.back(), 10000);
  EXPECT_LT(st.layer_order.front(), 0.2);  // the packed random start is already disordered
  const auto problems = sph::validate_run_file(c.output.file, true);
  for (const auto& p : problems) ADD_FAILURE() << p;
  const sph::Results stored = sph::read_results(c.output.file);
  EXPECT_EQ(stored.arrangement, r.results.arrangement);
  EXPECT_EQ(stored.S_diss.drift, r.results.S_diss.drift);
  EXPECT_EQ(stored.layer_order, r.results.layer_order);
}

TEST(Run, StepLimitRefusesLongRunsWithAnEstimate) {
  sph::Config c = sph::default_config();
  c.run.step_limit = 5000;
  c.output.file = temp_file("refused.h5");
  std::filesystem::remove(c.output.file);
  sph::RunOptions options;
  options.progress = sph::ProgressMode::None;
  try {
    sph::run_case_default(c, options);
    FAIL() << "a run of 10000 steps passed a limit of 5000";
  } catch (const sph::RunError& e) {
    EXPECT_EQ(e.exit_code, 3);
    const std::string msg = e.what();
    EXPECT_NE(msg.find("10000 steps"), std::string::npos) << msg;
    EXPECT_NE(msg.find("run.step_limit = 5000"), std::string::npos) << msg;
    EXPECT_NE(msg.find("steps/s"), std::string::npos) << msg;
    EXPECT_NE(msg.find("--allow-long"), std::string::npos) << msg;
  }
  EXPECT_FALSE(std::filesystem::exists(c.output.file));
}

// A short run (strain 2, 400 steps, 20 samples in the averaging window) for the stop tests.
sph::Config short_case(const std::string& file) {
  sph::Config c = sph::default_config();
  c.packing.start = "lattice";  // the perfect lattice needs no packing: these tests are about the time loop
  c.shear.total_strain = 2.0;
  c.output.file = temp_file(file);
  return c;
}

TEST(Run, NonFiniteStateStopsAndKeepsTheFile) {
  sph::Config c = short_case("nan.h5");
  sph::RunOptions options;
  options.progress = sph::ProgressMode::None;
  options.inject_nan_at_step = 57;
  try {
    sph::run_case_default(c, options);
    FAIL() << "a NaN velocity went unnoticed";
  } catch (const sph::RunError& e) {
    EXPECT_EQ(e.exit_code, 6);
    EXPECT_NE(std::string(e.what()).find("non-finite"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("step 60"), std::string::npos) << e.what();  // first sample after 57
  }
  EXPECT_EQ(sph::read_status(c.output.file).rfind("failed: non-finite", 0), 0u) << sph::read_status(c.output.file);
  EXPECT_TRUE(sph::validate_run_file(c.output.file, false).empty());
  // Samples of steps 0, 10, ..., 50 are kept.
  EXPECT_EQ(sph::read_timeseries(c.output.file).size(), 6u);
}

TEST(Run, InterruptKeepsEverythingWritten) {
  sph::Config c = short_case("interrupted.h5");
  sph::RunOptions options;
  options.progress = sph::ProgressMode::None;
  options.raise_sigint_at_step = 125;
  try {
    sph::run_case_default(c, options);
    FAIL() << "SIGINT did not stop the run";
  } catch (const sph::RunError& e) {
    EXPECT_EQ(e.exit_code, 130);
    EXPECT_NE(std::string(e.what()).find("interrupted"), std::string::npos) << e.what();
  }
  EXPECT_EQ(sph::read_status(c.output.file).rfind("failed: interrupted", 0), 0u);
  EXPECT_TRUE(sph::validate_run_file(c.output.file, false).empty());
  const auto samples = sph::read_timeseries(c.output.file);
  ASSERT_EQ(samples.size(), 13u);  // steps 0..120
  EXPECT_EQ(samples.back().step, 120);
}

}  // namespace
