// analyze and predict: points generated exactly from known laws are fitted back, written, read, and the
// prediction at a new input reproduces the laws (a round trip through the analysis file).
#include <cmath>
#include <filesystem>
#include <vector>

#include <gtest/gtest.h>

#include "study/analysis.hpp"
#include "study/predict.hpp"

namespace sph::test {
void expect_same_laws_and_predictions(const ScalingLaws& a, const ScalingLaws& b, const PredictInput& in);
}

namespace {

struct Laws {
  double k = 0.97, a = 3e-4, b = 2.1, mu_s = 0.05, I0 = 4e-3, beta_inert = 0.8, beta_int = 0.25, m_int = 0.66;
  double p19(double x) const { return 1.0 / (1.0 / (beta_inert * x * x) + 1.0 / (beta_int * std::pow(x, m_int))); }
  double p18(double J) const { return mu_s + (1.0 - mu_s) / (I0 / J + 1.0); }
};

std::vector<sph::AnalysisPoint> exact_points(const Laws& L) {
  std::vector<sph::AnalysisPoint> pts;
  int id = 0;
  for (double Re : {1e-4, 1e-3, 1e-2, 1e-1})
    for (double Ma : {6e-6, 6e-5, 6e-4, 6e-3}) {
      sph::AnalysisPoint q;
      q.class_id = id++;
      q.Re = Re;
      q.Ma = Ma;
      q.x19 = Ma / std::sqrt(Re);
      q.P_norm = L.p19(q.x19);
      q.P_norm_stderr = 0.01 * q.P_norm;
      q.rho_dev = q.P_norm / L.k;
      q.rho_dev_stderr = 0.01 * q.rho_dev;
      q.J = q.P_norm;
      q.J_stderr = q.P_norm_stderr;
      const double I = Ma / std::sqrt(q.P_norm);
      q.Re_over_I = Re / I;
      q.Re_over_I_stderr = 0.005 * q.Re_over_I;
      q.kin = (id % 3 == 0 ? -1.0 : 1.0) * L.a * std::pow(q.Re_over_I, L.b);
      q.kin_stderr = 0.02 * std::fabs(q.kin);
      q.pot_ratio = L.p18(q.J);
      q.pot_ratio_stderr = 0.01 * q.pot_ratio;
      q.diss_dev = 10.0 * q.P_norm;  // grows with the pressure
      q.diss_dev_stderr = 1e-4;
      pts.push_back(q);
    }
  return pts;
}

TEST(Analysis, ExactPointsFitBackAndPredictRoundTrips) {
  const Laws L;
  const sph::Analysis a = sph::analyze_points(exact_points(L));
  ASSERT_TRUE(a.eq16 && a.eq17 && a.eq18 && a.eq19) << (a.notes.empty() ? "" : a.notes[0]);
  EXPECT_NEAR(a.eq16->k.value / L.k, 1.0, 1e-6);
  EXPECT_NEAR(a.eq17->a.value / L.a, 1.0, 1e-5);
  EXPECT_NEAR(a.eq17->b.value, L.b, 1e-6);
  EXPECT_NEAR(a.eq18->mu_s.value / L.mu_s, 1.0, 1e-5);
  EXPECT_NEAR(a.eq18->I0.value / L.I0, 1.0, 1e-5);
  EXPECT_NEAR(a.eq19->beta_inert.value / L.beta_inert, 1.0, 1e-5);
  EXPECT_NEAR(a.eq19->beta_int.value / L.beta_int, 1.0, 1e-5);
  EXPECT_NEAR(a.eq19->m_int.value, L.m_int, 1e-6);
  // diss_dev = 10 P: within 0.5 % (+ 2 sigma = 2e-4) up to P = 5.2e-4.
  ASSERT_EQ(a.threshold.status, sph::fit::ThresholdStatus::bracketed);
  EXPECT_LT(a.threshold.lower, 5.2e-4);
  EXPECT_GT(a.threshold.upper, 5.2e-4);

  const std::string prefix = (std::filesystem::temp_directory_path() / "sphshear-tests" / "analysis").string();
  std::filesystem::create_directories(std::filesystem::path(prefix).parent_path());
  sph::write_analysis(a, prefix, "synthetic");
  EXPECT_TRUE(std::filesystem::exists(prefix + ".csv"));
  EXPECT_TRUE(std::filesystem::exists(prefix + ".md"));
  const sph::ScalingLaws laws = sph::load_scaling_laws(prefix + ".h5");

  // A new input inside the range: s = 2e-4 m, shear rate 300 1/s, eta0 = 0.05 Pa s, B = 4e3 Pa.
  const sph::PredictInput in{2e-4, 300.0, 0.05, 4e3};
  const sph::Prediction p = sph::predict(laws, in);
  const double Re = 1000.0 * 300.0 * 4e-8 / 0.05, Ma = 300.0 * 2e-4 / std::sqrt(7.0 * 4e3 / 1000.0);
  EXPECT_NEAR(p.Re / Re, 1.0, 1e-14);
  EXPECT_NEAR(p.Ma / Ma, 1.0, 1e-14);
  const double x = Ma / std::sqrt(Re), P = L.p19(x);
  EXPECT_NEAR(p.P_norm / P, 1.0, 1e-5);
  EXPECT_NEAR(p.P_tot / (P * 7.0 * 4e3), 1.0, 1e-5);
  EXPECT_NEAR(p.density_error / (P / L.k), 1.0, 1e-5);
  EXPECT_NEAR(p.pot_ratio / L.p18(P), 1.0, 1e-5);
  const double I = Ma / std::sqrt(P);
  EXPECT_NEAR(p.eta_kin_over_eta0 / (L.a * std::pow(Re / I, L.b)), 1.0, 1e-4);
  EXPECT_NEAR(p.eta_pot_over_eta0 / (L.p18(P) * P * Re / (Ma * Ma)), 1.0, 1e-5);
  EXPECT_NEAR(p.diss_deviation / (10.0 * P), 1.0, 1e-9);  // log-log interpolation of a power law is exact
  EXPECT_TRUE(p.warnings.empty()) << p.warnings[0];
  // Outside the range (Ma = 0.60, Re = 0.1: Ma/Re^(1/2) = 1.9 > 0.6): a warning.
  const sph::Prediction far = sph::predict(laws, sph::PredictInput{1e-3, 1000.0, 10.0, 400.0});
  ASSERT_FALSE(far.warnings.empty());
  EXPECT_NE(far.warnings[0].find("outside the fitted range"), std::string::npos);

  // The TOML form written next to it (PREFIX.laws.toml) holds the same laws, to the bit, and predicts the same
  // numbers; so do the laws made in memory from the analysis.
  ASSERT_TRUE(std::filesystem::exists(prefix + ".laws.toml"));
  const sph::ScalingLaws toml = sph::load_scaling_laws(prefix + ".laws.toml");
  EXPECT_EQ(toml.source, laws.source);
  EXPECT_EQ(laws.source, "analysis of synthetic");
  EXPECT_NEAR(toml.k_stderr, a.eq16->k.stderr_, 0.0);
  EXPECT_NEAR(toml.m_int_stderr, a.eq19->m_int.stderr_, 0.0);
  for (const sph::PredictInput& q : {in, sph::PredictInput{1e-3, 1000.0, 10.0, 400.0}, sph::PredictInput{1e-5, 10.0, 1e-3, 4e6}}) {
    sph::test::expect_same_laws_and_predictions(toml, laws, q);
    sph::test::expect_same_laws_and_predictions(sph::scaling_laws_from_analysis(a, "analysis of synthetic"), laws, q);
  }
}

}  // namespace
