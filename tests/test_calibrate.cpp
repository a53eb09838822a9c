// sphshear calibrate: the weighted line fit, its root and the propagated error on synthetic data with a known
// answer; the option checks; and a tiny end-to-end calibration (mechanics only, not the physics value).
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <vector>

#include <gtest/gtest.h>

#include "study/calibrate.hpp"
#include "engine/run.hpp"
#include "io/run_file.hpp"
#include "study/fits.hpp"

namespace {

double gaussian(std::mt19937_64& rng) {  // Box-Muller, as in test_fits.cpp
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double u1 = 1.0 - u(rng), u2 = u(rng);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
}

// The calibration design: xi0 * {0.9, 1, 1.1}, two seeds each.
const std::vector<double> kXi = {0.9 * 23.9, 0.9 * 23.9, 23.9, 23.9, 1.1 * 23.9, 1.1 * 23.9};

TEST(CalibrateFit, ExactLineAndRoot) {
  const double c0 = 0.0145, c1 = 0.0400578;
  std::vector<double> y, s;
  for (double x : kXi) {
    y.push_back(c0 + c1 * x);
    s.push_back(0.002 + 0.0001 * x);
  }
  const sph::LineFit f = sph::weighted_line_fit(kXi, y, s);
  EXPECT_NEAR(f.c0, c0, 1e-13);
  EXPECT_NEAR(f.c1, c1, 1e-14);
  EXPECT_LT(f.chi2, 1e-20);
  EXPECT_EQ(f.dof, 4);
  EXPECT_EQ(f.n_points, 6);
  const sph::LineRoot r = sph::solve_line(f, 1.0);
  EXPECT_NEAR(r.x, (1.0 - c0) / c1, 1e-11);
  EXPECT_DOUBLE_EQ(r.scale, 1.0);  // chi2/dof < 1 does not shrink the error
  EXPECT_DOUBLE_EQ(r.stderr_, r.stderr_unscaled);
  EXPECT_GT(r.stderr_, 0.0);
}

// The closed form agrees with the project's Levenberg-Marquardt on the same line (values and covariance).
TEST(CalibrateFit, LineFitMatchesLevenbergMarquardt) {
  std::mt19937_64 rng(7);
  std::vector<double> y, s;
  for (double x : kXi) {
    s.push_back(0.002 * (1.0 + 0.5 * std::sin(x)));
    y.push_back(0.01 + 0.0415 * x + s.back() * gaussian(rng));
  }
  const sph::LineFit f = sph::weighted_line_fit(kXi, y, s);
  sph::fit::Model line;
  line.f = [](double x, const std::vector<double>& p) { return p[0] + p[1] * x; };
  line.gradient = [](double x, const std::vector<double>&, std::vector<double>& g) {
    g[0] = 1.0;
    g[1] = x;
  };
  const sph::fit::FitResult lm = sph::fit::levenberg_marquardt(
      line, kXi, y, s, {sph::fit::Parameter::free("c0", 0.0), sph::fit::Parameter::free("c1", 0.04)});
  ASSERT_TRUE(lm.converged) << lm.message;
  EXPECT_NEAR(f.c0, lm.values[0], 1e-9);
  EXPECT_NEAR(f.c1, lm.values[1], 1e-10);
  EXPECT_NEAR(f.var_c0 / lm.cov(0, 0), 1.0, 1e-8);
  EXPECT_NEAR(f.var_c1 / lm.cov(1, 1), 1.0, 1e-8);
  EXPECT_NEAR(f.cov_c0_c1 / lm.cov(0, 1), 1.0, 1e-8);
  EXPECT_NEAR(f.chi2, lm.chi2, 1e-9 * (1.0 + lm.chi2));
  EXPECT_NEAR(f.p_value, lm.p_value, 1e-9);
}

// Over many noisy data sets with a known answer, xi* is unbiased and its error matches its scatter: the pulls
// (xi* - truth)/stderr_unscaled have mean ~0 and spread ~1, and the headline error covers the truth at least
// as often as one sigma should.
TEST(CalibrateFit, RootErrorMatchesTheScatterOverSeeds) {
  const double xi_true = 24.6, c0 = 0.0145, c1 = (1.0 - c0) / xi_true;
  const int trials = 2000;
  double sum = 0, sum2 = 0;
  int covered = 0, covered_unscaled = 0;
  for (int t = 0; t < trials; ++t) {
    std::mt19937_64 rng(1000 + t);
    std::vector<double> y, s;
    for (std::size_t i = 0; i < kXi.size(); ++i) {
      s.push_back(0.0015 + 0.001 * static_cast<double>(i % 3));
      y.push_back(c0 + c1 * kXi[i] + s.back() * gaussian(rng));
    }
    const sph::LineRoot r = sph::solve_line(sph::weighted_line_fit(kXi, y, s), 1.0);
    ASSERT_TRUE(std::isfinite(r.x) && r.stderr_unscaled > 0);
    EXPECT_GE(r.stderr_, r.stderr_unscaled);
    const double pull = (r.x - xi_true) / r.stderr_unscaled;
    sum += pull;
    sum2 += pull * pull;
    covered_unscaled += std::fabs(pull) < 1.0;
    covered += std::fabs(r.x - xi_true) < r.stderr_;
  }
  const double mean = sum / trials, spread = std::sqrt(sum2 / trials - mean * mean);
  EXPECT_LT(std::fabs(mean), 0.08) << "mean pull";           // 3.5 sigma of the mean of 2000 unit pulls is 0.078
  EXPECT_NEAR(spread, 1.0, 0.06) << "pull spread";
  EXPECT_NEAR(covered_unscaled / double(trials), 0.683, 0.035);
  EXPECT_GE(covered / double(trials), 0.683 - 0.035);
}

TEST(CalibrateFit, BadInputIsRefused) {
  EXPECT_THROW(sph::weighted_line_fit({1.0}, {1.0}, {1.0}), std::invalid_argument);
  EXPECT_THROW(sph::weighted_line_fit({1.0, 1.0}, {1.0, 2.0}, {1.0, 1.0}), std::invalid_argument);
  EXPECT_THROW(sph::weighted_line_fit({1.0, 2.0}, {1.0, 2.0}, {1.0, 0.0}), std::invalid_argument);
  EXPECT_THROW(sph::weighted_line_fit({1.0, 2.0}, {1.0, NAN}, {1.0, 1.0}), std::invalid_argument);
  EXPECT_THROW(sph::weighted_line_fit({1.0, 2.0}, {1.0, 2.0}, {1.0}), std::invalid_argument);
}

std::string config_error(const sph::CalibrateOptions& o) {
  try {
    sph::calibration_members(o);
  } catch (const sph::ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(CalibrateOptions, OutOfRangeOptionsAreRefusedByName) {
  sph::CalibrateOptions o;
  o.h_over_s = 0.0;
  EXPECT_NE(config_error(o).find("--h-over-s = 0 is out of range (allowed: (0, 3])"), std::string::npos) << config_error(o);
  o.h_over_s = 3.5;
  EXPECT_NE(config_error(o).find("--h-over-s = 3.5"), std::string::npos);
  o = sph::CalibrateOptions{};
  o.seeds = 0;
  EXPECT_NE(config_error(o).find("--seeds = 0 is out of range"), std::string::npos) << config_error(o);
  o = sph::CalibrateOptions{};
  o.xi0 = -1.0;
  EXPECT_NE(config_error(o).find("--xi0 = -1 is out of range"), std::string::npos) << config_error(o);
  o = sph::CalibrateOptions{};
  o.total_strain = 0.0;
  EXPECT_NE(config_error(o).find("--total-strain = 0"), std::string::npos) << config_error(o);
  o = sph::CalibrateOptions{};
  o.overrides = {"fluid.xi=20"};
  EXPECT_NE(config_error(o).find("--xi0"), std::string::npos) << config_error(o);
  o.overrides = {"output.file=x.h5"};
  EXPECT_NE(config_error(o).find("--out-dir"), std::string::npos) << config_error(o);
  o.overrides = {"fluid.nonsense=1"};
  EXPECT_NE(config_error(o).find("fluid.nonsense"), std::string::npos) << config_error(o);
}

TEST(CalibrateOptions, MembersFollowTheDesign) {
  sph::CalibrateOptions o;
  o.seeds = 2;
  o.xi0 = 20.0;
  o.h_over_s = 1.2;
  o.total_strain = 3.0;
  o.overrides = {"fluid.B=4e4", "packing.seed=5"};
  o.out_dir = "runs";
  const std::vector<sph::Config> m = sph::calibration_members(o);
  ASSERT_EQ(m.size(), 6u);
  const double xi[] = {18.0, 18.0, 20.0, 20.0, 22.0, 22.0};
  for (std::size_t k = 0; k < m.size(); ++k) {
    EXPECT_NEAR(m[k].fluid.xi, xi[k], 1e-12);
    EXPECT_EQ(m[k].packing.seed, 5 + static_cast<int>(k % 2));
    EXPECT_EQ(m[k].packing.start, "random");  // the default protocol (docs/initial-state.md)
    EXPECT_EQ(m[k].packing.perturbation, 0.0);
    EXPECT_EQ(m[k].particles.h_over_s, 1.2);
    EXPECT_EQ(m[k].shear.total_strain, 3.0);
    EXPECT_EQ(m[k].fluid.B, 4e4);
  }
  EXPECT_EQ(m[0].output.file, "runs/xi18-seed5.h5");
  EXPECT_EQ(m[5].output.file, "runs/xi22-seed6.h5");
}

// The warnings of a finished calibration, on constructed members: high pressure, extrapolation.
TEST(CalibrateFit, WarnsAboutHighPressureAndExtrapolation) {
  sph::Calibration c;
  c.base = sph::calibration_base(c.options);
  for (double xi : {20.0, 22.0, 24.0}) {
    sph::CalibrationMember m;
    m.xi = xi;
    m.seed = 1;
    m.ok = true;
    m.r = xi / 30.0;  // r = 1 at xi = 30: beyond the sampled range
    m.r_stderr = 0.002;
    m.P_norm = xi == 22.0 ? 2e-3 : 5e-4;
    c.members.push_back(m);
  }
  sph::fit_calibration(c);
  ASSERT_TRUE(c.fitted);
  EXPECT_NEAR(c.root.x, 30.0, 1e-9);
  ASSERT_EQ(c.warnings.size(), 2u);
  EXPECT_NE(c.warnings[0].find("above 0.001 in 1 member(s) (xi = 22, seed 1: 0.002)"), std::string::npos) << c.warnings[0];
  EXPECT_NE(c.warnings[1].find("outside the sampled range"), std::string::npos) << c.warnings[1];
  // A failed member is reported and left out; one usable xi is not enough for a line.
  c.members[1].ok = false;
  c.members[1].error = "packing failed";
  c.members[2].ok = false;
  sph::fit_calibration(c);
  EXPECT_FALSE(c.fitted);
  EXPECT_NE(sph::format_calibration(c).find("xi* not determined"), std::string::npos);
}

// The whole command on a tiny case: three members (one seed), strain 0.5, run files and the result file.
TEST(CalibrateRun, TinyEndToEnd) {
  const auto dir = std::filesystem::temp_directory_path() / "sphshear-tests" / "calibrate";
  std::filesystem::remove_all(dir);
  sph::CalibrateOptions o;
  o.seeds = 1;
  o.total_strain = 0.5;
  // A lattice perturbed by 0.2 packs in a few thousand steps, the random start in about 15 000: the test is
  // about the calibration's mechanics, not its start.
  o.overrides = {"packing.start=lattice", "packing.perturbation=0.2", "output.sample_every=2"};
  o.out_dir = (dir / "runs").string();
  std::ostringstream log;
  o.run.progress = sph::ProgressMode::Lines;  // into `log`: it says which members share a packed state
  o.run.log = &log;
  const auto t0 = std::chrono::steady_clock::now();
  const sph::Calibration c = sph::run_calibration(o);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_EQ(c.members.size(), 3u);
  for (const sph::CalibrationMember& m : c.members) {
    EXPECT_TRUE(m.ok) << m.error;
    EXPECT_TRUE(std::filesystem::exists(m.file)) << m.file;
    EXPECT_TRUE(std::isfinite(m.r) && m.r_stderr > 0);
    EXPECT_GT(m.steps, 0);
  }
  EXPECT_EQ(c.members[1].file, (dir / "runs" / "xi23.9-seed1.h5").string());
  ASSERT_TRUE(c.fitted);
  EXPECT_TRUE(std::isfinite(c.root.x));
  EXPECT_TRUE(std::isfinite(c.root.stderr_));
  EXPECT_GT(c.fit.c1, 0.0);
  const std::string path = (dir / "calibrate.toml").string();
  std::ofstream(path) << sph::calibration_to_toml(c);
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  EXPECT_NE(text.str().find("schema = \"sphshear-calibrate/1\""), std::string::npos);
  EXPECT_NE(text.str().find("\nxi = "), std::string::npos);
  EXPECT_EQ(text.str().find("xi = nan"), std::string::npos);
  EXPECT_NE(sph::format_calibration(c).find("xi* = "), std::string::npos);
  RecordProperty("seconds", std::to_string(seconds));
  // One packing for the three members of the seed: the others start from its state, which is the one a member
  // packed alone has, to the bit.
  const std::string text_log = log.str();
  std::size_t shared = 0;
  for (std::size_t at = text_log.find("the packed state of member 0"); at != std::string::npos;
       at = text_log.find("the packed state of member 0", at + 1))
    ++shared;
  EXPECT_EQ(shared, 2u) << text_log;
  sph::Config alone = c.base;  // the overrides, h/s and total strain applied
  alone.fluid.xi = c.members[2].xi;
  alone.output.file = (dir / "alone.h5").string();
  sph::RunOptions quiet;
  quiet.progress = sph::ProgressMode::None;
  quiet.log = &log;
  sph::run_case_default(alone, quiet);
  const std::vector<std::int64_t> steps = sph::read_snapshot_steps(alone.output.file);
  ASSERT_FALSE(steps.empty());
  EXPECT_EQ(sph::read_snapshot(alone.output.file, 0).position, sph::read_snapshot(c.members[2].file, 0).position);
  EXPECT_EQ(sph::read_packing(alone.output.file).resting_pressure,
            sph::read_packing(c.members[2].file).resting_pressure);
}

}  // namespace
