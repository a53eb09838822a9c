// History-dependent states: the mean over seeds and its standard error, the drift statistic of stationarity,
// the random start and the pre-shear, and seeds as a dimension of a sweep (the sweep file's per-seed values,
// the class means, and the analysis of them).
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <Kokkos_Core.hpp>
#include <gtest/gtest.h>

#include "study/analysis.hpp"
#include "engine/averaging.hpp"
#include "io/config.hpp"
#include "io/h5io.hpp"
#include "engine/run.hpp"
#include "io/run_file.hpp"
#include "engine/simulation.hpp"
#include "sphshear_config.hpp"
#include "study/sweep.hpp"

namespace fs = std::filesystem;

namespace {

sph::Estimate est(double v, double e) {
  sph::Estimate x;
  x.value = v;
  x.stderr_ = e;
  return x;
}

TEST(SeedMean, SpreadBetweenSeedsOrWithinRunErrorsWhicheverIsLarger) {
  // Three seeds far apart compared with their errors: sd = 0.01 exactly (values 1.00, 1.01, 1.02), so the
  // error of the mean is sd/sqrt(3), not the within-run sqrt(3 * 0.001^2)/3.
  const sph::SeedMean a = sph::mean_over_seeds({est(1.00, 0.001), est(1.01, 0.001), est(1.02, 0.001)});
  EXPECT_EQ(a.n, 3);
  EXPECT_NEAR(a.mean.value, 1.01, 1e-15);
  EXPECT_NEAR(a.mean.stderr_, 0.01 / std::sqrt(3.0), 1e-15);
  EXPECT_NEAR(a.spread, 10.0, 1e-12);  // sd / rms(e) = 0.01 / 0.001
  // Three seeds that agree better than their errors: the within-run error of the mean bounds it from below.
  const sph::SeedMean b = sph::mean_over_seeds({est(2.0, 0.3), est(2.0, 0.4), est(2.0, 0.0)});
  EXPECT_DOUBLE_EQ(b.mean.value, 2.0);
  EXPECT_NEAR(b.mean.stderr_, std::sqrt(0.09 + 0.16) / 3.0, 1e-15);
  EXPECT_DOUBLE_EQ(b.spread, 0.0);
  // One seed: its own error; non-finite values do not count.
  const sph::SeedMean c = sph::mean_over_seeds({est(NAN, 1.0), est(3.0, 0.25)});
  EXPECT_EQ(c.n, 1);
  EXPECT_DOUBLE_EQ(c.mean.value, 3.0);
  EXPECT_DOUBLE_EQ(c.mean.stderr_, 0.25);
  EXPECT_TRUE(std::isnan(c.spread));
  const sph::SeedMean none = sph::mean_over_seeds({});
  EXPECT_EQ(none.n, 0);
  EXPECT_TRUE(std::isnan(none.mean.value));
}

TEST(Drift, TrendsAreFlaggedAndNoiseIsNot) {
  std::mt19937_64 gen(7);
  std::normal_distribution<double> noise(0.0, 1.0);
  std::vector<double> flat(4000), trend(4000), step(4000);
  for (std::size_t i = 0; i < flat.size(); ++i) {
    const double x = noise(gen);
    flat[i] = 5.0 + x;
    trend[i] = 5.0 + x + 1e-3 * static_cast<double>(i);  // the halves differ by 2 in means of noise 1
    step[i] = 5.0 + x + (i >= 2000 ? 0.5 : 0.0);         // a jump of half a standard deviation mid-window
  }
  // White noise: the two halves agree within a few standard errors (this seed gives |drift| < 2).
  EXPECT_LT(std::fabs(sph::drift_statistic(flat)), 2.0);
  // A trend of 2 between the halves' means: each half's block-averaging error grows with the trend inside
  // it (coarse blocks differ by the trend), which keeps the statistic near 9 here, still far above the limit.
  EXPECT_GT(sph::drift_statistic(trend), 6.0);
  EXPECT_GT(sph::drift_statistic(step), sph::kDriftLimit);
  // Too short, or constant: not measured.
  EXPECT_TRUE(std::isnan(sph::drift_statistic(std::vector<double>(15, 1.0))));
  EXPECT_TRUE(std::isnan(sph::drift_statistic(std::vector<double>(100, 1.0))));
  std::vector<double> jump(100, 1.0);
  for (std::size_t i = 50; i < 100; ++i) jump[i] = 2.0;
  EXPECT_EQ(sph::drift_statistic(jump), std::numeric_limits<double>::infinity());
}

TEST(Drift, ResultsCarryTheDriftOfEachQuantityAndItsLargest) {
  // Samples whose S_diss (-sigma_xz of the dissipative part) rises linearly over the window, the rest noise.
  sph::Config c = sph::default_config();
  const sph::Derived d = sph::derive(c);
  std::mt19937_64 gen(3);
  std::normal_distribution<double> noise(0.0, 1.0);
  std::vector<sph::Sample> samples;
  for (int k = 0; k <= 1000; ++k) {
    sph::Sample s;
    s.step = 10 * k;
    s.strain = 0.05 * k;
    s.stress_dissipative[2] = -(100.0 + 0.01 * k + noise(gen));
    s.stress_potential[2] = -noise(gen);
    s.stress_kinetic[2] = -noise(gen);
    for (int a = 0; a < 3; ++a) s.stress_potential[4 * a] = 80.0 + noise(gen);
    s.density_mean = 1000.0 + noise(gen);
    s.pressure_eos_mean = 90.0 + noise(gen);
    samples.push_back(s);
  }
  const sph::Results r = sph::compute_results(samples, c, d);
  EXPECT_EQ(r.n_samples_averaged, 501);
  EXPECT_GT(r.S_diss.drift, 6.0);
  EXPECT_LT(std::fabs(r.S_pot.drift), 4.0);
  EXPECT_EQ(r.max_drift_quantity, "S_diss");
  EXPECT_DOUBLE_EQ(r.max_abs_drift, std::fabs(r.S_diss.drift));
  EXPECT_DOUBLE_EQ(r.I.drift, -r.P_tot.drift);
}

TEST(Config, PackingStartAndPreStrain) {
  sph::Config c = sph::default_config();
  EXPECT_EQ(c.packing.start, "random");  // the protocol of docs/initial-state.md
  EXPECT_EQ(c.shear.pre_strain, 0.0);
  const std::int64_t n = sph::derive(c).n_steps;
  sph::apply_overrides(c, {"shear.pre_strain=25"});
  sph::validate(c);
  // The pre-shear adds its steps: strain 25 + 50 at the same dt.
  EXPECT_EQ(sph::derive(c).n_steps, n + n / 2);
  // A random start has no lattice to perturb.
  c.packing.perturbation = 0.2;
  EXPECT_THROW(sph::validate(c), sph::ConfigError);
  c.packing.start = "lattice";
  sph::validate(c);  // the lattice takes a perturbation
  c.packing.start = "random";
  c.packing.perturbation = 0.0;
  c.packing.start = "hexagonal";
  try {
    sph::validate(c);
    FAIL();
  } catch (const sph::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("packing.start"), std::string::npos) << e.what();
  }
  c.packing.start = "random";
  c.shear.pre_strain = -1.0;
  EXPECT_THROW(sph::validate(c), sph::ConfigError);
  // Round trip through TOML.
  c.shear.pre_strain = 12.5;
  const sph::Config back = sph::parse_config(sph::to_toml(c));
  EXPECT_EQ(back.packing.start, "random");
  EXPECT_EQ(back.shear.pre_strain, 12.5);
}

TEST(History, PreShearIsDiscardedAndTheWindowIsTheMeasuredRunsSecondHalf) {
  // The same trajectory with and without a pre-shear: the run with pre_strain P and total strain T averages
  // over [P + T/2, P + T], and its samples up to strain P + T are those of a run of total strain P + T.
  sph::Config c = sph::default_config();
  c.packing.start = "lattice";  // packs in a few thousand steps
  c.packing.perturbation = 0.2;
  c.shear.total_strain = 2.0;
  c.shear.pre_strain = 1.0;
  c.output.sample_every = 5;
  sph::RunOptions options;
  options.progress = sph::ProgressMode::None;
  options.write_file = false;
  const sph::RunSummary pre = sph::run_case_default(c, options);
  EXPECT_DOUBLE_EQ(pre.results.averaging_start_strain, 2.0);
  EXPECT_EQ(pre.steps, sph::derive(c).n_steps);
  sph::Config whole = c;
  whole.shear.pre_strain = 0.0;
  whole.shear.total_strain = 3.0;
  const sph::RunSummary plain = sph::run_case_default(whole, options);
  EXPECT_EQ(plain.steps, pre.steps);
  EXPECT_DOUBLE_EQ(plain.results.averaging_start_strain, 1.5);
  // 200 steps per unit strain: windows [2, 3] and [1.5, 3] are steps 400..600 and 300..600, sampled every 5.
  EXPECT_EQ(pre.results.n_samples_averaged, 41);
  EXPECT_EQ(plain.results.n_samples_averaged, 61);
}

TEST(History, RandomStartIsUniformSeededAndPacks) {
  sph::Config c = sph::default_config();
  c.packing.start = "random";
  sph::Simulation<Kokkos::DefaultHostExecutionSpace> a(c), b(c);
  a.set_random_positions(11);
  b.set_random_positions(11);
  const std::vector<double> xa = a.positions(), xb = b.positions();
  EXPECT_EQ(xa, xb);
  b.set_random_positions(12);
  EXPECT_NE(xa, b.positions());
  // Uniform in the box: every coordinate inside [-L/2, L/2), each axis's mean near 0 and variance near L^2/12.
  const double L = a.derived().L;
  for (int ax = 0; ax < 3; ++ax) {
    double m = 0.0, v = 0.0;
    const std::size_t n = xa.size() / 3;
    for (std::size_t i = 0; i < n; ++i) {
      const double x = xa[3 * i + ax];
      EXPECT_GE(x, -0.5 * L);
      EXPECT_LT(x, 0.5 * L);
      m += x;
      v += x * x;
    }
    m /= n;
    v /= n;
    EXPECT_LT(std::fabs(m), 4.0 * L / std::sqrt(12.0 * n));  // 4 standard errors of the mean
    EXPECT_NEAR(v, L * L / 12.0, 0.1 * L * L / 12.0);
  }
  const sph::PackingOutcome p = a.pack();
  EXPECT_TRUE(p.converged);
  EXPECT_GT(p.steps, 100);
  EXPECT_LT(p.max_grad_gamma, c.packing.tolerance);
  // The packed random start is a uniform fluid state: <Gamma> within 1 % of 1.
  EXPECT_NEAR(p.mean_gamma, 1.0, 0.01);
}

const std::string kExe = std::string(SPHSHEAR_BINARY_DIR) + "/sphshear";

TEST(Sweep, SeedsAreADimensionWithErrorsThatIncludeTheirSpread) {
  const std::string dir = (fs::temp_directory_path() / "sphshear-tests" / "seed-sweep").string();
  fs::remove_all(dir);
  // Three classes of 10, 34 and 335 steps (strain 0.05), each with three seeds (packing.seed 4, 5, 6), from
  // a lattice perturbed by 0.05 (it packs in a few hundred to a few thousand steps).
  const std::string text =
      "[sweep]\nname='seeds'\noutput_dir='" + dir + "'\nseeds=3\ndefault_tier='test'\n"
      "[grid]\nspacing=[1e-4, 1e-3]\nshear_rate=[10.0, 1000.0]\neta0=[0.1]\nB=[400.0, 4e4]\n"
      "[tiers]\ntest=400\n"
      "[base.shear]\ntotal_strain=0.05\n[base.packing]\nstart='lattice'\nperturbation=0.05\nseed=4\n[base.output]\nsample_every=2\n"
      // The shortest class has 10 steps (2 samples in its window): allowed here, where the mechanics are tested.
      "[base.run]\nmin_window_samples=2\n";
  const sph::SweepSpec spec = sph::parse_sweep_spec(text, "seeds.toml", ".");
  EXPECT_EQ(spec.seeds, 3);
  const sph::SweepPlan plan = sph::plan_sweep(spec, "");
  EXPECT_EQ(plan.seeds, 3);
  EXPECT_EQ(sph::plan_sweep(spec, "", 2).seeds, 2);
  EXPECT_THROW(sph::plan_sweep(spec, "", 101), sph::ConfigError);
  sph::SweepOptions options;
  options.executable = kExe;
  options.progress = sph::ProgressMode::None;
  std::ostringstream log;
  options.log = &log;
  const sph::SweepOutcome out = sph::run_sweep(spec, options);
  ASSERT_EQ(out.runs_total, 9);
  ASSERT_EQ(out.runs_done, 9) << log.str();

  const sph::h5::File f = sph::h5::File::open(out.sweep_file);
  const auto status = f.open_dataset("classes/status").read_int64s();
  const std::size_t nc = status.size();
  const auto seed = f.open_dataset("classes/seeds/seed").read_int64s();
  const auto sval = f.open_dataset("classes/seeds/S_diss_over_Sigma_shear").read_doubles();
  const auto serr = f.open_dataset("classes/seeds/S_diss_over_Sigma_shear_stderr").read_doubles();
  const auto cval = f.open_dataset("classes/S_diss_over_Sigma_shear").read_doubles();
  const auto cerr = f.open_dataset("classes/S_diss_over_Sigma_shear_stderr").read_doubles();
  const auto nseeds = f.open_dataset("classes/n_seeds").read_int64s();
  ASSERT_EQ(seed.size(), 3 * nc);
  int complete = 0;
  for (std::size_t c = 0; c < nc; ++c) {
    if (status[c] != 2) continue;
    ++complete;
    EXPECT_EQ(nseeds[c], 3);
    double m = 0.0, e2 = 0.0;
    for (std::size_t k = 0; k < 3; ++k) {
      const std::size_t q = 3 * c + k;
      EXPECT_EQ(seed[q], 4 + static_cast<std::int64_t>(k));
      // Each seed's value is its own run file's, normalised.
      const std::string run = dir + "/" + f.open_group("classes").read_attribute_string(
                                              "run_file_" + std::string(c < 10 ? "00" : "0") + std::to_string(c) +
                                              "_seed0" + std::to_string(k));
      const sph::Config rc = sph::parse_config(sph::h5::File::open(run).read_attribute_string("input_toml"));
      EXPECT_EQ(rc.packing.seed, seed[q]);
      const sph::Results r = sph::read_results(run);
      const sph::Derived d = sph::derive(rc);
      EXPECT_DOUBLE_EQ(sval[q], r.S_diss.value / d.Sigma_shear);
      EXPECT_DOUBLE_EQ(serr[q], r.S_diss.stderr_ / d.Sigma_shear);
      m += sval[q];
      e2 += serr[q] * serr[q];
    }
    m /= 3.0;
    double var = 0.0;
    for (std::size_t k = 0; k < 3; ++k) var += (sval[3 * c + k] - m) * (sval[3 * c + k] - m);
    const double sd = std::sqrt(var / 2.0);
    // The seeds are different packings: their values differ.
    EXPECT_GT(sd, 0.0);
    EXPECT_NEAR(cval[c], m, 1e-15 * std::fabs(m));
    EXPECT_NEAR(cerr[c], std::max(sd / std::sqrt(3.0), std::sqrt(e2) / 3.0), 1e-14 * cerr[c]);
  }
  EXPECT_EQ(complete, 3);

  // The analysis keeps the seeds behind each class and combines them the same way.
  const sph::SweepPoints pts = sph::load_sweep_points(out.sweep_file);
  ASSERT_EQ(pts.classes.size(), 3u);
  ASSERT_EQ(pts.seeds.size(), 9u);
  for (const sph::AnalysisPoint& q : pts.classes) {
    EXPECT_EQ(q.seeds, 3);
    EXPECT_NEAR(q.diss_dev + 1.0, cval[q.class_id], 1e-14);
    EXPECT_NEAR(q.diss_dev_stderr, cerr[q.class_id], 1e-14 * cerr[q.class_id]);
  }
  // Every run took structure samples: its arrangement is known (1 disordered or 2 layered).
  const auto arr = f.open_dataset("classes/seeds/arrangement").read_int64s();
  for (std::size_t c = 0; c < nc; ++c) {
    if (status[c] != 2) continue;
    for (std::size_t k = 0; k < 3; ++k) {
      EXPECT_TRUE(arr[3 * c + k] == 1 || arr[3 * c + k] == 2) << c << " " << k;
    }
  }
  // A second start keeps all nine runs.
  const sph::SweepOutcome again = sph::run_sweep(spec, options);
  EXPECT_EQ(again.runs_reused, 9);
}

TEST(Analysis, ClassesOnTwoBranchesAreSplitAndCanBeFittedApart) {
  // A sweep file written by hand: two classes of three seeds; in class 0 seed 1 is layered and seeds 2 and 3
  // disordered, class 1 is disordered throughout.
  const std::string path = (fs::temp_directory_path() / "sphshear-tests" / "branches-sweep.h5").string();
  fs::create_directories(fs::path(path).parent_path());
  const char* names[8] = {"S_kin_over_Sigma_shear", "S_pot_over_Sigma_shear", "S_diss_over_Sigma_shear",
                          "S_tot_over_Sigma_shear", "P_tot_over_Sigma_stiff", "rho_over_rho0",
                          "P_eos_over_Sigma_stiff", "I"};
  // Per seed (class-major): S_diss/Sigma_shear and P_tot/Sigma_stiff; the other results are fixed.
  const std::vector<double> diss = {0.953, 1.003, 1.005, 0.990, 0.991, 0.989};
  const std::vector<double> ptot = {1e-4, 4.5e-4, 4.6e-4, 3e-3, 3.1e-3, 2.9e-3};
  {
    sph::h5::File f = sph::h5::File::create(path);
    f.write_attribute("schema", std::string("sphshear-sweep/1"));
    sph::h5::Group g = f.create_group("classes");
    g.write_dataset("status", std::vector<std::int64_t>{2, 2}, {2});
    g.write_dataset("Re", std::vector<double>{0.1, 0.1}, {2});
    g.write_dataset("Ma", std::vector<double>{6e-4, 6e-3}, {2});
    sph::h5::Group sg = g.create_group("seeds");
    sg.write_dataset("status", std::vector<std::int64_t>(6, 2), {2, 3});
    sg.write_dataset("seed", std::vector<std::int64_t>{1, 2, 3, 1, 2, 3}, {2, 3});
    sg.write_dataset("max_abs_drift", std::vector<double>{1.0, 2.0, 0.5, 0.7, 5.5, 1.2}, {2, 3});
    sg.write_dataset("arrangement", std::vector<std::int64_t>{2, 1, 1, 1, 1, 1}, {2, 3});
    for (int k = 0; k < 8; ++k) {
      std::vector<double> v(6, 0.5), e(6, 0.001);
      if (k == 2) v = diss;
      if (k == 4) v = ptot;
      if (k == 5) v = std::vector<double>(6, 1.0001);
      sg.write_dataset(names[k], v, {2, 3});
      sg.write_dataset(std::string(names[k]) + "_stderr", e, {2, 3});
    }
  }
  const sph::SweepPoints all = sph::load_sweep_points(path);
  ASSERT_EQ(all.classes.size(), 2u);
  ASSERT_EQ(all.seeds.size(), 6u);
  EXPECT_EQ(all.classes[0].arrangement, sph::Arrangement::Unknown);  // its seeds disagree
  EXPECT_EQ(all.classes[1].arrangement, sph::Arrangement::Disordered);
  EXPECT_NEAR(all.classes[0].diss_dev, (0.953 + 1.003 + 1.005) / 3.0 - 1.0, 1e-15);
  EXPECT_DOUBLE_EQ(all.classes[1].max_abs_drift, 5.5);
  const sph::Analysis a = sph::analyze_sweep_points(all);
  ASSERT_EQ(a.branches.size(), 1u);
  const sph::BranchSplit& b = a.branches[0];
  EXPECT_EQ(b.class_id, 0);
  ASSERT_EQ(b.branches.size(), 2u);
  // std::map order: disordered (1) before layered (2).
  EXPECT_EQ(b.branches[0].arrangement, sph::Arrangement::Disordered);
  EXPECT_EQ(b.branches[0].seeds, 2);
  EXPECT_EQ(b.members[0], (std::vector<std::int64_t>{2, 3}));
  EXPECT_NEAR(b.branches[0].diss_dev, 0.004, 1e-15);
  EXPECT_EQ(b.branches[1].arrangement, sph::Arrangement::Layered);
  EXPECT_EQ(b.branches[1].seeds, 1);
  EXPECT_NEAR(b.branches[1].diss_dev, -0.047, 1e-15);
  // Class 1 drifts beyond the limit: the analysis says so.
  bool flagged = false;
  for (const std::string& n : a.notes) flagged = flagged || n.find("class 1: a run drifts") != std::string::npos;
  EXPECT_TRUE(flagged);
  const std::string report = sph::format_analysis_report(a, path);
  EXPECT_NE(report.find("## Classes on two branches"), std::string::npos);
  // Fits of one branch: the disordered one keeps both classes (class 0 with seeds 2 and 3), the layered one
  // only class 0.
  const sph::SweepPoints dis = sph::load_sweep_points(path, sph::Arrangement::Disordered);
  ASSERT_EQ(dis.classes.size(), 2u);
  EXPECT_EQ(dis.classes[0].seeds, 2);
  EXPECT_NEAR(dis.classes[0].P_norm, 4.55e-4, 1e-15);
  const sph::SweepPoints lay = sph::load_sweep_points(path, sph::Arrangement::Layered);
  ASSERT_EQ(lay.classes.size(), 1u);
  EXPECT_EQ(lay.classes[0].class_id, 0);
  EXPECT_EQ(lay.classes[0].seeds, 1);
  EXPECT_DOUBLE_EQ(lay.classes[0].diss_dev_stderr, 0.001);
}

}  // namespace
