// The TOML form of the scaling laws (laws/scaling_laws.hpp): a bit-exact round trip, the embedded reference laws, the
// rejection of unknown keys, and predictions that do not depend on which form the laws were read from. Then the
// errors of the predicted values: the covariances through both files, the first-order propagation against
// analytic derivatives and against Monte Carlo sampling of the parameters, and the fallback for older files.
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "study/analysis.hpp"
#include "io/config.hpp"
#include "io/h5io.hpp"
#include "io/number_format.hpp"
#include "study/predict.hpp"
#include "io/toml_text.hpp"

namespace {

std::uint64_t bits(double v) {
  std::uint64_t u;
  std::memcpy(&u, &v, sizeof u);
  return u;
}

#define EXPECT_SAME_BITS(a, b) EXPECT_EQ(bits(a), bits(b)) << #a << " = " << (a) << " vs " << (b)

void expect_same_info(const sph::LawFitInfo& a, const sph::LawFitInfo& b) {
  EXPECT_EQ(a.n_points, b.n_points);
  EXPECT_EQ(a.dof, b.dof);
  EXPECT_SAME_BITS(a.chi2, b.chi2);
  EXPECT_SAME_BITS(a.p_value, b.p_value);
  EXPECT_EQ(a.note, b.note);
  ASSERT_EQ(a.covariance.size(), b.covariance.size());
  for (std::size_t i = 0; i < a.covariance.size(); ++i) EXPECT_SAME_BITS(a.covariance[i], b.covariance[i]);
}

// Every stored field, doubles compared bit for bit (origin is not stored).
void expect_same_laws(const sph::ScalingLaws& a, const sph::ScalingLaws& b) {
  EXPECT_EQ(a.has_eq16, b.has_eq16);
  EXPECT_EQ(a.has_eq17, b.has_eq17);
  EXPECT_EQ(a.has_eq18, b.has_eq18);
  EXPECT_EQ(a.has_eq19, b.has_eq19);
  for (auto [x, y] : {std::pair{a.k, b.k}, {a.k_stderr, b.k_stderr}, {a.a, b.a}, {a.a_stderr, b.a_stderr}, {a.b, b.b},
                      {a.b_stderr, b.b_stderr}, {a.mu_s, b.mu_s}, {a.mu_s_stderr, b.mu_s_stderr}, {a.I0, b.I0},
                      {a.I0_stderr, b.I0_stderr}, {a.beta_inert, b.beta_inert}, {a.beta_inert_stderr, b.beta_inert_stderr},
                      {a.beta_int, b.beta_int}, {a.beta_int_stderr, b.beta_int_stderr}, {a.m_int, b.m_int},
                      {a.m_int_stderr, b.m_int_stderr}, {a.x_c, b.x_c}, {a.x_c_stderr, b.x_c_stderr},
                      {a.threshold, b.threshold}, {a.threshold_lower, b.threshold_lower},
                      {a.threshold_upper, b.threshold_upper}, {a.x19_min, b.x19_min}, {a.x19_max, b.x19_max}})
    EXPECT_SAME_BITS(x, y);
  expect_same_info(a.eq16_fit, b.eq16_fit);
  expect_same_info(a.eq17_fit, b.eq17_fit);
  expect_same_info(a.eq18_fit, b.eq18_fit);
  expect_same_info(a.eq19_fit, b.eq19_fit);
  EXPECT_EQ(a.threshold_status, b.threshold_status);
  ASSERT_EQ(a.p_points.size(), b.p_points.size());
  ASSERT_EQ(a.diss_points.size(), b.diss_points.size());
  for (std::size_t i = 0; i < a.p_points.size(); ++i) EXPECT_SAME_BITS(a.p_points[i], b.p_points[i]);
  for (std::size_t i = 0; i < a.diss_points.size(); ++i) EXPECT_SAME_BITS(a.diss_points[i], b.diss_points[i]);
  EXPECT_EQ(a.source, b.source);
}

void expect_same_prediction(const sph::Prediction& a, const sph::Prediction& b) {
  for (auto [x, y] : {std::pair{a.Re, b.Re}, {a.Ma, b.Ma}, {a.x19, b.x19}, {a.P_norm, b.P_norm}, {a.P_tot, b.P_tot},
                      {a.density_error, b.density_error}, {a.I, b.I}, {a.pot_ratio, b.pot_ratio},
                      {a.eta_pot_over_eta0, b.eta_pot_over_eta0}, {a.eta_kin_over_eta0, b.eta_kin_over_eta0},
                      {a.diss_deviation, b.diss_deviation}, {a.P_norm_stderr, b.P_norm_stderr},
                      {a.P_tot_stderr, b.P_tot_stderr}, {a.density_error_stderr, b.density_error_stderr},
                      {a.I_stderr, b.I_stderr}, {a.pot_ratio_stderr, b.pot_ratio_stderr},
                      {a.eta_pot_stderr, b.eta_pot_stderr}, {a.eta_kin_stderr, b.eta_kin_stderr}})
    EXPECT_SAME_BITS(x, y);
  EXPECT_EQ(a.diagonal_only, b.diagonal_only);
  EXPECT_EQ(a.below_threshold, b.below_threshold);
  EXPECT_EQ(a.unavailable, b.unavailable);
  EXPECT_EQ(a.warnings, b.warnings);
}

// Values that are hard to print: long mantissas, subnormal, huge, negative zero, nan, inf.
sph::ScalingLaws awkward_laws() {
  sph::ScalingLaws L;
  L.has_eq16 = true;
  L.k = 0.1 + 0.2;
  L.k_stderr = 1.0 / 3.0;
  L.eq16_fit = {7, 6, 5.000000000000001, 0.65919589417171, "", {1.0 / 9.0}};
  L.has_eq17 = false;  // absent: its parameters keep their defaults
  L.eq17_fit.note = "fit did not converge (\"b\" ran off: \\ tab\t, newline\n, ü)";
  L.has_eq18 = true;
  L.mu_s = -0.0;
  L.mu_s_stderr = 4.9406564584124654e-324;
  L.I0 = 1e300;
  L.I0_stderr = 2.2250738585072014e-308;
  L.eq18_fit = {3, 1, 7.583558142343556, 0.005890305834438576, "", {4.9406564584124654e-324, -0.0, -0.0, 1e-300}};
  L.has_eq19 = true;
  L.beta_inert = 29.638241292037446;
  L.beta_inert_stderr = std::numeric_limits<double>::quiet_NaN();
  L.beta_int = 0.07340550720137443;
  L.beta_int_stderr = std::numeric_limits<double>::infinity();
  L.m_int = 2.0 / 3.0;
  L.m_int_stderr = 1e-17;
  L.x_c = 0.014466784309252058;
  L.x_c_stderr = -std::numeric_limits<double>::infinity();
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  L.eq19_fit = {3, 0, 0.0, nan, "", {nan, 0.1 + 0.2, -inf, 0.1 + 0.2, inf, 1.0 / 3.0, -inf, 1.0 / 3.0, 2.5e-310}};
  L.threshold = std::numeric_limits<double>::quiet_NaN();
  L.threshold_lower = 0.0;
  L.threshold_upper = std::numeric_limits<double>::infinity();
  L.threshold_status = "all_within";
  L.x19_min = 1.0 / 7.0;
  L.x19_max = 1e5;
  L.p_points = {1e-9, 0.004302593245687923, 3.0};
  L.diss_points = {-0.028427405548305806, 0.0, 123456789.0};
  L.source = "test \"laws\" from nowhere";
  return L;
}

// The message of the ConfigError that parsing `text` throws ("" if none).
std::string parse_error(const std::string& text) {
  try {
    sph::parse_scaling_laws(text, "test.laws.toml");
  } catch (const sph::ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(PredictLaws, TomlRoundTripIsBitExact) {
  const sph::ScalingLaws L = awkward_laws();
  const std::string text = sph::scaling_laws_to_toml(L);
  const sph::ScalingLaws back = sph::parse_scaling_laws(text, "round trip");
  expect_same_laws(L, back);
  EXPECT_EQ(back.origin, "round trip");
  EXPECT_EQ(sph::scaling_laws_to_toml(back), text);  // and the text is a fixed point
  // No numbers are written for an absent law.
  const std::size_t eq17 = text.find("[eq17]"), eq18 = text.find("[eq18]");
  ASSERT_NE(eq17, std::string::npos);
  EXPECT_EQ(text.substr(eq17, eq18 - eq17).find("a = "), std::string::npos) << text.substr(eq17, eq18 - eq17);
}

TEST(PredictLaws, EmbeddedReferenceLawsParse) {
  const sph::ScalingLaws ref = sph::reference_scaling_laws();
  EXPECT_FALSE(ref.source.empty());
  EXPECT_EQ(ref.origin, sph::reference_laws_origin);
  // The embedded copy is the file in the source tree.
  const sph::ScalingLaws file =
      sph::load_scaling_laws(std::string(SPHSHEAR_SOURCE_DIR) + "/inputs/reference-laws.toml");
  expect_same_laws(ref, file);
  // Predict with them at the default case (Re = 0.1, Ma = 0.06, inside the fitted range): absent laws are
  // named, present ones give finite numbers.
  const sph::Prediction p = sph::predict(ref, sph::PredictInput{1e-4, 1000.0, 0.1, 400.0});
  EXPECT_EQ(std::isfinite(p.P_norm), ref.has_eq19);
  EXPECT_EQ(std::isfinite(p.density_error), ref.has_eq19 && ref.has_eq16);
  EXPECT_EQ(std::isfinite(p.eta_kin_over_eta0), ref.has_eq19 && ref.has_eq17);
  EXPECT_EQ(std::isfinite(p.eta_pot_over_eta0), ref.has_eq19 && ref.has_eq18);
  const int absent = !ref.has_eq16 + !ref.has_eq17 + !ref.has_eq18 + !ref.has_eq19;
  EXPECT_EQ(p.unavailable.size(), static_cast<std::size_t>(absent));
  const std::string out = sph::format_prediction(p, sph::PredictInput{1e-4, 1000.0, 0.1, 400.0}, ref);
  EXPECT_NE(out.find("reference laws: " + ref.source), std::string::npos) << out;
  // They carry the covariance of each present law, whose diagonal gives the stderr values (to the bit, or both
  // NaN for dof = 0), so predict propagates without the diagonal fallback.
  auto diagonal_is_stderr = [](const char* law, const sph::LawFitInfo& f, const std::vector<double>& sd) {
    const std::size_t n = sd.size();
    ASSERT_EQ(f.covariance.size(), n * n) << law;
    for (std::size_t j = 0; j < n; ++j) {
      const double from_cov = std::sqrt(f.covariance[j * n + j]);
      if (!(std::isnan(from_cov) && std::isnan(sd[j]))) {
        EXPECT_SAME_BITS(from_cov, sd[j]) << law << " " << j;
      }
    }
  };
  if (ref.has_eq16) diagonal_is_stderr("eq16", ref.eq16_fit, {ref.k_stderr});
  if (ref.has_eq17) diagonal_is_stderr("eq17", ref.eq17_fit, {ref.a_stderr, ref.b_stderr});
  if (ref.has_eq18) diagonal_is_stderr("eq18", ref.eq18_fit, {ref.mu_s_stderr, ref.I0_stderr});
  if (ref.has_eq19)
    diagonal_is_stderr("eq19", ref.eq19_fit, {ref.beta_inert_stderr, ref.beta_int_stderr, ref.m_int_stderr});
  EXPECT_TRUE(p.diagonal_only.empty());
  if (ref.has_eq19 && ref.eq19_fit.dof > 0) {
    EXPECT_GT(p.P_norm_stderr, 0.0);
  }
}

TEST(PredictLaws, AbsentLawsAreNamedNotInvented) {
  sph::ScalingLaws L = awkward_laws();
  L.has_eq19 = false;
  L.eq19_fit = sph::LawFitInfo{};
  L.eq19_fit.note = "fit did not converge (m_int ran off)";
  const sph::ScalingLaws back = sph::parse_scaling_laws(sph::scaling_laws_to_toml(L), "t");
  ASSERT_FALSE(back.has_eq19);
  const sph::Prediction p = sph::predict(back, sph::PredictInput{1e-4, 1000.0, 0.1, 400.0});
  EXPECT_TRUE(std::isnan(p.P_norm));
  EXPECT_TRUE(std::isnan(p.density_error));
  EXPECT_TRUE(std::isnan(p.diss_deviation));
  ASSERT_EQ(p.unavailable.size(), 2u);  // Eq. 19 (everything that needs the pressure) and Eq. 17
  EXPECT_NE(p.unavailable[0].find("Eq. 19 (fit did not converge (m_int ran off)): cannot predict the total pressure"),
            std::string::npos)
      << p.unavailable[0];
  EXPECT_NE(p.unavailable[1].find("Eq. 17"), std::string::npos);
  EXPECT_NE(p.unavailable[1].find("kinetic viscosity"), std::string::npos);
}

TEST(PredictLaws, UnknownKeysAndTablesAreRejectedByName) {
  const std::string text = sph::scaling_laws_to_toml(awkward_laws());
  auto insert_after = [&](const std::string& anchor, const std::string& line) {
    std::string t = text;
    const std::size_t at = t.find('\n', t.find(anchor));
    return t.insert(at + 1, line + "\n");
  };
  std::string e = parse_error(insert_after("[eq16]", "kk = 1.0"));
  EXPECT_NE(e.find("unknown key 'eq16.kk'"), std::string::npos) << e;
  EXPECT_NE(e.find("test.laws.toml:"), std::string::npos) << e;
  e = parse_error(insert_after("[eq17]", "a = 1.0"));  // parameters of an absent law
  EXPECT_NE(e.find("unknown key 'eq17.a'"), std::string::npos) << e;
  e = parse_error(insert_after("[points]", "x20_min = 1.0"));
  EXPECT_NE(e.find("unknown key 'points.x20_min'"), std::string::npos) << e;
  e = parse_error("extra = 1\n" + text);
  EXPECT_NE(e.find("unknown key 'extra'"), std::string::npos) << e;
  e = parse_error(text + "\n[eq20]\nfitted = false\n");
  EXPECT_NE(e.find("unknown key 'eq20'"), std::string::npos) << e;
  // Missing keys and wrong types are named too.
  std::string t = text;
  t.erase(t.find("k_stderr = "), t.find('\n', t.find("k_stderr = ")) - t.find("k_stderr = ") + 1);
  e = parse_error(t);
  EXPECT_NE(e.find("missing key 'eq16.k_stderr'"), std::string::npos) << e;
  t = text;
  t.replace(t.find("dof = 6"), 7, "dof = \"6\"");
  e = parse_error(t);
  EXPECT_NE(e.find("'eq16.dof' must be an integer"), std::string::npos) << e;
  e = parse_error(text.substr(0, text.find("[points]")));
  EXPECT_NE(e.find("missing table [points]"), std::string::npos) << e;
}

// A law that cannot be fitted (Eq. 19: 3 parameters, 2 points) is absent in both files of an analysis, with the
// analysis note as the reason, and predict names what it cannot predict.
TEST(PredictLaws, AbsentLawThroughTheAnalysisFiles) {
  std::vector<sph::AnalysisPoint> pts;
  for (double Re : {0.1, 0.01}) {
    sph::AnalysisPoint q;
    q.class_id = static_cast<int>(pts.size());
    q.Re = Re;
    q.Ma = 0.006;
    q.x19 = q.Ma / std::sqrt(Re);
    q.P_norm = 0.2 * q.x19;
    q.P_norm_stderr = 0.01 * q.P_norm;
    q.rho_dev = q.P_norm;
    q.rho_dev_stderr = 0.01 * q.rho_dev;
    q.J = q.P_norm;
    q.J_stderr = q.P_norm_stderr;
    q.Re_over_I = Re / (q.Ma / std::sqrt(q.P_norm));
    q.Re_over_I_stderr = 0.01 * q.Re_over_I;
    q.kin = 1e-4 * q.Re_over_I;
    q.kin_stderr = 0.02 * q.kin;
    q.pot_ratio = 0.02 + q.P_norm;
    q.pot_ratio_stderr = 1e-3;
    q.diss_dev = -0.03 - q.P_norm;
    q.diss_dev_stderr = 1e-3;
    pts.push_back(q);
  }
  const sph::Analysis a = sph::analyze_points(pts);
  ASSERT_FALSE(a.eq19.has_value());
  const std::string prefix = (std::filesystem::temp_directory_path() / "sphshear-tests" / "absent").string();
  std::filesystem::create_directories(std::filesystem::path(prefix).parent_path());
  sph::write_analysis(a, prefix, "two points", "test source");
  const sph::ScalingLaws h5 = sph::load_scaling_laws(prefix + ".h5"), toml = sph::load_scaling_laws(prefix + ".laws.toml");
  expect_same_laws(h5, toml);
  EXPECT_EQ(h5.source, "test source");
  EXPECT_FALSE(toml.has_eq19);
  EXPECT_NE(toml.eq19_fit.note.find("not fitted"), std::string::npos) << toml.eq19_fit.note;
  const sph::PredictInput in{1e-4, 1000.0, 0.1, 4e4};
  const sph::Prediction p = sph::predict(toml, in);
  expect_same_prediction(p, sph::predict(h5, in));
  EXPECT_TRUE(std::isnan(p.P_norm));
  ASSERT_FALSE(p.unavailable.empty());
  EXPECT_NE(p.unavailable[0].find("no fit of Eq. 19 (" + toml.eq19_fit.note + "): cannot predict the total pressure"),
            std::string::npos)
      << p.unavailable[0];
  const std::string out = sph::format_prediction(p, in, toml);
  EXPECT_NE(out.find("P_tot/Sigma_stiff = not predicted  (Eq. 19 absent)"), std::string::npos) << out;
}

// The reference laws against the analysis file they were made from, when it is at hand (it is not part of the
// repository): SPHSHEAR_REFERENCE_ANALYSIS=/path/to/analysis.h5 (see the header of inputs/reference-laws.toml).
TEST(PredictLaws, EmbeddedLawsPredictAsTheirAnalysisFile) {
  const char* path = std::getenv("SPHSHEAR_REFERENCE_ANALYSIS");
  if (!path || !*path) GTEST_SKIP() << "set SPHSHEAR_REFERENCE_ANALYSIS to the analysis .h5 of the reference laws";
  const sph::ScalingLaws ref = sph::reference_scaling_laws(), h5 = sph::load_scaling_laws(path);
  expect_same_laws(ref, h5);
  for (const sph::PredictInput& in : {sph::PredictInput{1e-4, 1000.0, 0.1, 400.0}, sph::PredictInput{1e-4, 1000.0, 0.1, 4e4},
                                      sph::PredictInput{3e-5, 300.0, 0.01, 1e4}, sph::PredictInput{1e-3, 1.0, 1e-3, 4e6}})
    expect_same_prediction(sph::predict(ref, in), sph::predict(h5, in));
}

// ---- Errors of the predicted values ------------------------------------------------------------------------

// Standard normal numbers: std::mt19937_64 (the same bits everywhere) and a polar Box-Muller transform.
class Normal {
 public:
  explicit Normal(std::uint64_t seed) : gen_(seed) {}
  double operator()() {
    if (spare_ok_) {
      spare_ok_ = false;
      return spare_;
    }
    double u, v, r2;
    do {
      u = 2.0 * unit() - 1.0;
      v = 2.0 * unit() - 1.0;
      r2 = u * u + v * v;
    } while (r2 >= 1.0 || r2 == 0.0);
    const double f = std::sqrt(-2.0 * std::log(r2) / r2);
    spare_ = v * f;
    spare_ok_ = true;
    return u * f;
  }

 private:
  double unit() { return static_cast<double>(gen_() >> 11) * 0x1.0p-53; }  // [0, 1)
  std::mt19937_64 gen_;
  double spare_ = 0.0;
  bool spare_ok_ = false;
};

// C_ij = rho_ij sd_i sd_j (rho row-major with unit diagonal).
std::vector<double> covariance_of(const std::vector<double>& sd, const std::vector<double>& rho) {
  const std::size_t n = sd.size();
  std::vector<double> c(n * n);
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = 0; j < n; ++j) c[i * n + j] = rho[i * n + j] * sd[i] * sd[j];
  return c;
}

// Lower Cholesky factor (row-major) of a symmetric positive definite n x n matrix.
std::vector<double> cholesky(const std::vector<double>& c, std::size_t n) {
  std::vector<double> l(n * n, 0.0);
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = 0; j <= i; ++j) {
      double sum = c[i * n + j];
      for (std::size_t k = 0; k < j; ++k) sum -= l[i * n + k] * l[j * n + k];
      l[i * n + j] = i == j ? std::sqrt(sum) : sum / l[j * n + j];
    }
  return l;
}

// All four laws with parameters near the reference ones, standard errors of `rel` of each value (b: rel/5
// absolute, so that (Re/I)^b stays within ~1 %) and strong correlations (like those of the reference fits).
sph::ScalingLaws known_laws(double rel) {
  sph::ScalingLaws L;
  L.has_eq16 = L.has_eq17 = L.has_eq18 = L.has_eq19 = true;
  L.k = 0.99;
  L.a = 1.8e-4;
  L.b = 1.8;
  L.mu_s = 0.005;
  L.I0 = 0.41;
  L.beta_inert = 32.5;
  L.beta_int = 0.075;
  L.m_int = 0.6;
  L.k_stderr = rel * L.k;
  L.a_stderr = rel * L.a;
  L.b_stderr = rel / 5.0;
  L.mu_s_stderr = rel * L.mu_s;
  L.I0_stderr = rel * L.I0;
  L.beta_inert_stderr = rel * L.beta_inert;
  L.beta_int_stderr = rel * L.beta_int;
  L.m_int_stderr = rel * L.m_int;
  L.eq16_fit = {7, 6, 6.0, 0.42, "", {L.k_stderr * L.k_stderr}};
  L.eq17_fit = {7, 5, 5.0, 0.42, "", covariance_of({L.a_stderr, L.b_stderr}, {1.0, 0.6, 0.6, 1.0})};
  L.eq18_fit = {7, 5, 5.0, 0.42, "", covariance_of({L.mu_s_stderr, L.I0_stderr}, {1.0, -0.5, -0.5, 1.0})};
  L.eq19_fit = {7, 4, 4.0, 0.42, "",
                covariance_of({L.beta_inert_stderr, L.beta_int_stderr, L.m_int_stderr},
                              {1.0, 0.5, 0.7, 0.5, 1.0, 0.9, 0.7, 0.9, 1.0})};
  L.x19_min = 1e-3;
  L.x19_max = 0.3;
  L.p_points = {1e-4, 1e-3, 1e-2, 1e-1};
  L.diss_points = {-0.04, -0.03, -0.035, -0.07};
  L.source = "known laws of the test";
  return L;
}

// Two inputs: the default case (x = 0.19, inertial branch of Eq. 19 negligible) and one at the Eq. 19 crossover
// (x = 0.0128, both branches equal), where the correlations of the Eq. 19 parameters matter most.
const sph::PredictInput kDefaultCase{1e-4, 1000.0, 0.1, 400.0};
const sph::PredictInput kCrossover{1e-4, 1000.0, 0.1, 8.7e4};

// sqrt(g^T C g).
double quadratic(const std::vector<double>& g, const std::vector<double>& c) {
  const std::size_t n = g.size();
  double s = 0.0;
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = 0; j < n; ++j) s += g[i] * c[i * n + j] * g[j];
  return std::sqrt(s);
}

// The analytic first-order errors of the quantities (independent of predict's numerical Jacobian).
struct AnalyticErrors {
  double P, P_err, density_err, I_err, pot_err, eta_pot_err, eta_kin_err;
};
AnalyticErrors analytic_errors(const sph::ScalingLaws& L, const sph::PredictInput& in) {
  const double cs = std::sqrt(in.eos_exponent * in.B / in.rho0);
  const double Re = in.rho0 * in.shear_rate * in.spacing * in.spacing / in.eta0, Ma = in.shear_rate * in.spacing / cs;
  const double x = Ma / std::sqrt(Re);
  // Eq. 19: P = (A^-1 + B^-1)^-1, A = beta_inert x^2, B = beta_int x^m.
  const double A = L.beta_inert * x * x, B = L.beta_int * std::pow(x, L.m_int), P = 1.0 / (1.0 / A + 1.0 / B);
  const std::vector<double> dP{P * P / (L.beta_inert * A), P * P / (L.beta_int * B), P * P * std::log(x) / B};
  AnalyticErrors e{};
  e.P = P;
  e.P_err = quadratic(dP, L.eq19_fit.covariance);
  // Eq. 16: rho/rho0 - 1 = P/k.
  e.density_err = std::hypot(e.P_err / L.k, P * L.k_stderr / (L.k * L.k));
  // I = Ma P^-1/2.
  const double I = Ma / std::sqrt(P);
  e.I_err = I * e.P_err / (2.0 * P);
  // Eq. 18: r = mu_s + (1 - mu_s)/(I0/P + 1); eta_pot = r P Re/Ma^2.
  const double u = L.I0 / P + 1.0, r = L.mu_s + (1.0 - L.mu_s) / u;
  const double dr_dmu = 1.0 - 1.0 / u, dr_dI0 = -(1.0 - L.mu_s) / (u * u * P),
               dr_dP = (1.0 - L.mu_s) * L.I0 / (u * u * P * P);
  e.pot_err = std::hypot(quadratic({dr_dmu, dr_dI0}, L.eq18_fit.covariance), dr_dP * e.P_err);
  const double f = Re / (Ma * Ma);
  e.eta_pot_err = std::hypot(f * P * quadratic({dr_dmu, dr_dI0}, L.eq18_fit.covariance), f * (r + P * dr_dP) * e.P_err);
  // Eq. 17: eta_kin = a (Re/I)^b with Re/I = Re P^(1/2)/Ma, so d eta_kin/dP = eta_kin b/(2P).
  const double K = L.a * std::pow(Re / I, L.b);
  e.eta_kin_err = std::hypot(quadratic({K / L.a, K * std::log(Re / I)}, L.eq17_fit.covariance), K * L.b / (2.0 * P) * e.P_err);
  return e;
}

// Removes every covariance_parameters/covariance pair from a laws TOML text: a file as written before them.
std::string without_covariance(std::string text) {
  for (std::size_t at; (at = text.find("covariance_parameters = ")) != std::string::npos;) {
    const std::size_t end = text.find("\n]\n", at);
    text.erase(at, end + 3 - at);
  }
  return text;
}

TEST(PredictErrors, CovarianceRoundTripsThroughTomlToTheBit) {
  const sph::ScalingLaws L = known_laws(0.01);
  const std::string text = sph::scaling_laws_to_toml(L);
  EXPECT_NE(text.find("covariance_parameters = [\"beta_inert\", \"beta_int\", \"m_int\"]\ncovariance = ["),
            std::string::npos)
      << text;
  const sph::ScalingLaws back = sph::parse_scaling_laws(text, "round trip");
  for (const auto& [a, b] : {std::pair{&L.eq16_fit, &back.eq16_fit}, {&L.eq17_fit, &back.eq17_fit},
                             {&L.eq18_fit, &back.eq18_fit}, {&L.eq19_fit, &back.eq19_fit}}) {
    ASSERT_EQ(a->covariance.size(), b->covariance.size());
    ASSERT_FALSE(b->covariance.empty());
    for (std::size_t i = 0; i < a->covariance.size(); ++i) EXPECT_SAME_BITS(a->covariance[i], b->covariance[i]);
  }
  expect_same_laws(L, back);
  expect_same_prediction(sph::predict(L, kCrossover), sph::predict(back, kCrossover));
  // Awkward entries (nan, inf, subnormal, -0.0) too; the text is a fixed point.
  const sph::ScalingLaws awkward = awkward_laws();
  const sph::ScalingLaws awkward_back = sph::parse_scaling_laws(sph::scaling_laws_to_toml(awkward), "t");
  ASSERT_EQ(awkward_back.eq19_fit.covariance.size(), 9u);
  EXPECT_TRUE(std::isnan(awkward_back.eq19_fit.covariance[0]));
  EXPECT_SAME_BITS(awkward_back.eq18_fit.covariance[1], -0.0);
  EXPECT_SAME_BITS(awkward_back.eq18_fit.covariance[0], 4.9406564584124654e-324);
  EXPECT_EQ(sph::scaling_laws_to_toml(awkward_back), sph::scaling_laws_to_toml(awkward));
}

TEST(PredictErrors, MalformedCovarianceIsRejectedByName) {
  const std::string text = sph::scaling_laws_to_toml(known_laws(0.01));
  auto replaced = [&](const std::string& from, const std::string& to) {
    std::string t = text;
    const std::size_t at = t.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return t.replace(at, from.size(), to);
  };
  std::string e = parse_error(replaced("[\"a\", \"b\"]", "[\"b\", \"a\"]"));
  EXPECT_NE(e.find("eq17.covariance_parameters = [b, a] must be [a, b]"), std::string::npos) << e;
  // An asymmetric matrix: change one off-diagonal entry of Eq. 18.
  const sph::ScalingLaws L = known_laws(0.01);
  e = parse_error(replaced(fmt::format("[{}, {}]", sph::toml_text::number(L.eq18_fit.covariance[0]),
                                       sph::toml_text::number(L.eq18_fit.covariance[1])),
                           fmt::format("[{}, 1.0]", sph::toml_text::number(L.eq18_fit.covariance[0]))));
  EXPECT_NE(e.find("eq18.covariance is not symmetric: entry (0, 1) = 1.0"), std::string::npos) << e;
  // A 1 x 1 matrix for the 2 parameters of Eq. 17.
  {
    std::string t = text;
    const std::size_t at = t.find("covariance = [", t.find("[eq17]"));
    t.replace(at, t.find("\n]\n", at) + 2 - at, "covariance = [[1.0]]");
    e = parse_error(t);
    EXPECT_NE(e.find("key 'eq17.covariance' must be an array of 2 rows of 2 numbers"), std::string::npos) << e;
  }
  // One key without the other.
  {
    std::string t = text;
    const std::size_t at = t.find("covariance_parameters = [\"k\"]");
    t.erase(at, t.find('\n', at) + 1 - at);
    e = parse_error(t);
    EXPECT_NE(e.find("[eq16] has covariance but no covariance_parameters (expected [k])"), std::string::npos) << e;
  }
}

// For the density error P/k with only k uncertain: sigma = P sigma_k/k^2 (first order, exactly), and the
// pressure itself has no error.
TEST(PredictErrors, DensityErrorWithOnlyEq16UncertainIsPSigmaKOverKSquared) {
  sph::ScalingLaws L = known_laws(0.01);
  L.beta_inert_stderr = L.beta_int_stderr = L.m_int_stderr = 0.0;
  L.eq19_fit.covariance.assign(9, 0.0);
  L.k_stderr = 0.02;
  L.eq16_fit.covariance = {0.02 * 0.02};
  for (const sph::PredictInput& in : {kDefaultCase, kCrossover}) {
    const sph::Prediction p = sph::predict(L, in);
    EXPECT_EQ(p.P_norm_stderr, 0.0);
    EXPECT_EQ(p.I_stderr, 0.0);
    const double expected = p.P_norm * 0.02 / (L.k * L.k);
    EXPECT_NEAR(p.density_error_stderr / expected, 1.0, 1e-7) << p.density_error_stderr << " vs " << expected;
    // The error scales with sigma_k: doubling it doubles the error.
    sph::ScalingLaws L2 = L;
    L2.eq16_fit.covariance = {4.0 * 0.02 * 0.02};
    EXPECT_NEAR(sph::predict(L2, in).density_error_stderr / (2.0 * expected), 1.0, 1e-7);
  }
}

// Every propagated error against the analytic partial derivatives, with full, strongly correlated covariances.
TEST(PredictErrors, PropagationMatchesAnalyticDerivatives) {
  const sph::ScalingLaws L = known_laws(0.05);
  for (const sph::PredictInput& in : {kDefaultCase, kCrossover, sph::PredictInput{3e-5, 300.0, 0.01, 1e4}}) {
    const sph::Prediction p = sph::predict(L, in);
    const AnalyticErrors e = analytic_errors(L, in);
    ASSERT_NEAR(p.P_norm / e.P, 1.0, 1e-14);
    EXPECT_GT(p.P_norm_stderr, 0.0);
    EXPECT_NEAR(p.P_norm_stderr / e.P_err, 1.0, 1e-7) << in.B;
    EXPECT_NEAR(p.P_tot_stderr / (e.P_err * 7.0 * in.B), 1.0, 1e-7);
    EXPECT_NEAR(p.density_error_stderr / e.density_err, 1.0, 1e-7);
    EXPECT_NEAR(p.I_stderr / e.I_err, 1.0, 1e-7);
    EXPECT_NEAR(p.pot_ratio_stderr / e.pot_err, 1.0, 1e-7);
    EXPECT_NEAR(p.eta_pot_stderr / e.eta_pot_err, 1.0, 1e-7);
    EXPECT_NEAR(p.eta_kin_stderr / e.eta_kin_err, 1.0, 1e-7);
    EXPECT_TRUE(p.diagonal_only.empty());
  }
}

// Monte Carlo: parameters drawn from the multivariate normal of each law's covariance (Cholesky, fixed seed,
// 20 000 samples, relative errors ~1 %: the first order is then accurate); the sample standard deviation of each
// quantity matches the propagated error within 3 % (its statistical error is 0.5 %). At the crossover the
// errors without the correlations (diagonal only) are off by far more, so the check sees the correlations.
TEST(PredictErrors, PropagationMatchesMonteCarloSampling) {
  const sph::ScalingLaws L = known_laws(0.01);
  using Member = double sph::ScalingLaws::*;
  const std::vector<std::pair<std::vector<Member>, const std::vector<double>*>> laws{
      {{&sph::ScalingLaws::k}, &L.eq16_fit.covariance},
      {{&sph::ScalingLaws::a, &sph::ScalingLaws::b}, &L.eq17_fit.covariance},
      {{&sph::ScalingLaws::mu_s, &sph::ScalingLaws::I0}, &L.eq18_fit.covariance},
      {{&sph::ScalingLaws::beta_inert, &sph::ScalingLaws::beta_int, &sph::ScalingLaws::m_int},
       &L.eq19_fit.covariance}};
  std::vector<std::vector<double>> factors;
  for (const auto& [members, c] : laws) factors.push_back(cholesky(*c, members.size()));
  for (const sph::PredictInput& in : {kDefaultCase, kCrossover}) {
    const sph::Prediction p = sph::predict(L, in);
    const std::vector<double> propagated{p.P_norm_stderr, p.density_error_stderr, p.I_stderr,
                                         p.pot_ratio_stderr, p.eta_pot_stderr, p.eta_kin_stderr};
    constexpr int kSamples = 20000;
    Normal normal(20261213);
    const double v0[6] = {p.P_norm, p.density_error, p.I, p.pot_ratio, p.eta_pot_over_eta0, p.eta_kin_over_eta0};
    std::vector<double> sum(6, 0.0), sum2(6, 0.0);
    sph::ScalingLaws S = L;
    for (int s = 0; s < kSamples; ++s) {
      for (std::size_t l = 0; l < laws.size(); ++l) {
        const std::vector<Member>& members = laws[l].first;
        const std::size_t n = members.size();
        std::vector<double> z(n);
        for (double& zi : z) zi = normal();
        for (std::size_t i = 0; i < n; ++i) {
          double d = 0.0;
          for (std::size_t j = 0; j <= i; ++j) d += factors[l][i * n + j] * z[j];
          S.*members[i] = L.*members[i] + d;
        }
      }
      const sph::Prediction q = sph::predict(S, in);
      const double v[6] = {q.P_norm, q.density_error, q.I, q.pot_ratio, q.eta_pot_over_eta0, q.eta_kin_over_eta0};
      for (int k = 0; k < 6; ++k) {  // about the unperturbed value, which the mean approaches to O(sigma^2)
        const double d = v[k] - v0[k];
        sum[k] += d;
        sum2[k] += d * d;
      }
    }
    const char* names[6] = {"P_norm", "density_error", "I", "pot_ratio", "eta_pot", "eta_kin"};
    for (int k = 0; k < 6; ++k) {
      const double mean = sum[k] / kSamples, sd = std::sqrt((sum2[k] - kSamples * mean * mean) / (kSamples - 1));
      ASSERT_GT(propagated[k], 0.0) << names[k];
      EXPECT_NEAR(sd / propagated[k], 1.0, 0.03) << names[k] << " at B = " << in.B << ": sample sd " << sd
                                                 << ", propagated " << propagated[k];
    }
    if (in.B == kCrossover.B) {
      sph::ScalingLaws diagonal = L;
      for (sph::LawFitInfo* f : {&diagonal.eq16_fit, &diagonal.eq17_fit, &diagonal.eq18_fit, &diagonal.eq19_fit})
        f->covariance.clear();
      const sph::Prediction d = sph::predict(diagonal, in);
      EXPECT_GT(d.P_norm_stderr / p.P_norm_stderr, 1.5) << "the correlations of Eq. 19 should shrink the error here";
    }
  }
}

// Files from before the covariance was stored (a laws TOML without the keys, an analysis .h5 without the
// attributes) still load; predict then takes the stderr values as uncorrelated and says so.
TEST(PredictErrors, FilesWithoutCovarianceLoadAndWarn) {
  const sph::ScalingLaws L = known_laws(0.05);
  const std::string old_text = without_covariance(sph::scaling_laws_to_toml(L));
  ASSERT_EQ(old_text.find("covariance_parameters ="), std::string::npos) << old_text;
  ASSERT_EQ(old_text.find("\ncovariance ="), std::string::npos) << old_text;
  const sph::ScalingLaws old = sph::parse_scaling_laws(old_text, "old.laws.toml");
  EXPECT_TRUE(old.eq16_fit.covariance.empty() && old.eq19_fit.covariance.empty());
  const sph::Prediction p = sph::predict(old, kCrossover);
  EXPECT_EQ(p.diagonal_only, (std::vector<std::string>{"Eq. 16", "Eq. 17", "Eq. 18", "Eq. 19"}));
  ASSERT_FALSE(p.warnings.empty());
  EXPECT_NE(p.warnings.back().find("correlations unknown: diagonal errors only"), std::string::npos)
      << p.warnings.back();
  EXPECT_NE(sph::format_prediction(p, kCrossover, old).find("warning: correlations unknown: diagonal errors only"),
            std::string::npos);
  // The diagonal errors: the analytic ones with the correlations set to zero.
  sph::ScalingLaws diag = L;
  diag.eq17_fit.covariance = covariance_of({L.a_stderr, L.b_stderr}, {1, 0, 0, 1});
  diag.eq18_fit.covariance = covariance_of({L.mu_s_stderr, L.I0_stderr}, {1, 0, 0, 1});
  diag.eq19_fit.covariance =
      covariance_of({L.beta_inert_stderr, L.beta_int_stderr, L.m_int_stderr}, {1, 0, 0, 0, 1, 0, 0, 0, 1});
  const AnalyticErrors e = analytic_errors(diag, kCrossover);
  EXPECT_NEAR(p.P_norm_stderr / e.P_err, 1.0, 1e-7);
  EXPECT_NEAR(p.eta_kin_stderr / e.eta_kin_err, 1.0, 1e-7);
  EXPECT_NEAR(p.eta_pot_stderr / e.eta_pot_err, 1.0, 1e-7);
  // With the covariance there is no such warning.
  for (const std::string& w : sph::predict(L, kCrossover).warnings)
    EXPECT_EQ(w.find("correlations unknown"), std::string::npos) << w;
}

// Points with scatter about known laws (chi2 > 0), for analyses with finite scaled covariances.
std::vector<sph::AnalysisPoint> scattered_points() {
  const sph::ScalingLaws L = known_laws(0.0);
  std::vector<sph::AnalysisPoint> pts;
  int id = 0;
  for (double Re : {1e-3, 1e-2, 1e-1})
    for (double Ma : {6e-4, 6e-3, 6e-2}) {
      const double wobble = 1.0 + 0.02 * std::sin(3.0 * id + 1.0);  // deterministic scatter of ~2 %
      sph::AnalysisPoint q;
      q.class_id = id++;
      q.Re = Re;
      q.Ma = Ma;
      q.x19 = Ma / std::sqrt(Re);
      q.P_norm = wobble / (1.0 / (L.beta_inert * q.x19 * q.x19) + 1.0 / (L.beta_int * std::pow(q.x19, L.m_int)));
      q.P_norm_stderr = 0.01 * q.P_norm;
      q.rho_dev = q.P_norm / L.k * (2.0 - wobble);
      q.rho_dev_stderr = 0.01 * q.rho_dev;
      q.J = q.P_norm;
      q.J_stderr = q.P_norm_stderr;
      q.Re_over_I = Re / (Ma / std::sqrt(q.P_norm));
      q.Re_over_I_stderr = 0.005 * q.Re_over_I;
      q.kin = L.a * std::pow(q.Re_over_I, L.b) * wobble;
      q.kin_stderr = 0.01 * q.kin;
      q.pot_ratio = (L.mu_s + (1.0 - L.mu_s) / (L.I0 / q.J + 1.0)) * (2.0 - wobble);
      q.pot_ratio_stderr = 0.01 * q.pot_ratio;
      q.diss_dev = -0.03 - q.P_norm;
      q.diss_dev_stderr = 1e-3;
      pts.push_back(q);
    }
  return pts;
}

// analyze writes the scaled covariance of each fit (fit::FitResult::covariance_scaled, whose diagonal gives the
// _stderr values) as /fits/eqNN/covariance with covariance_parameters, and the same bits into the laws TOML;
// deleting the attributes makes an older analysis file, which loads with the diagonal fallback.
TEST(PredictErrors, AnalysisFilesCarryTheScaledCovariance) {
  const sph::Analysis a = sph::analyze_points(scattered_points());
  ASSERT_TRUE(a.eq16 && a.eq17 && a.eq18 && a.eq19) << (a.notes.empty() ? "" : a.notes[0]);
  const std::string prefix = (std::filesystem::temp_directory_path() / "sphshear-tests" / "covariance").string();
  std::filesystem::create_directories(std::filesystem::path(prefix).parent_path());
  sph::write_analysis(a, prefix, "scattered points", "test source");
  const std::vector<std::pair<const char*, const sph::fit::FitResult*>> fits{
      {"eq16", &a.eq16->fit}, {"eq17", &a.eq17->fit}, {"eq18", &a.eq18->fit}, {"eq19", &a.eq19->fit}};
  {
    const sph::h5::File f = sph::h5::File::open(prefix + ".h5");
    for (const auto& [law, fit] : fits) {
      const sph::h5::Group g = f.open_group(std::string("fits/") + law);
      const std::size_t n = fit->values.size();
      ASSERT_EQ(g.attribute_shape("covariance"), (sph::h5::Shape{n, n})) << law;
      const std::vector<double> c = g.read_attribute_doubles("covariance");
      ASSERT_EQ(c.size(), fit->covariance_scaled.size());
      for (std::size_t i = 0; i < c.size(); ++i) EXPECT_SAME_BITS(c[i], fit->covariance_scaled[i]);
      for (std::size_t j = 0; j < n; ++j) {
        EXPECT_TRUE(std::isfinite(c[j * n + j]) && c[j * n + j] > 0) << law;
        EXPECT_SAME_BITS(std::sqrt(c[j * n + j]), fit->stderr_[j]);
      }
      std::string names;
      for (const std::string& s : fit->names) names += (names.empty() ? "" : ", ") + s;
      EXPECT_EQ(g.read_attribute_string("covariance_parameters"), names);
    }
  }
  const sph::ScalingLaws h5 = sph::load_scaling_laws(prefix + ".h5"), toml = sph::load_scaling_laws(prefix + ".laws.toml");
  expect_same_laws(h5, toml);  // covariances included, bit for bit
  EXPECT_SAME_BITS(toml.eq19_fit.covariance[2], a.eq19->fit.covariance_scaled[2]);
  const sph::Prediction p = sph::predict(h5, kCrossover);
  expect_same_prediction(p, sph::predict(toml, kCrossover));
  EXPECT_TRUE(p.diagonal_only.empty());
  EXPECT_TRUE(std::isfinite(p.P_norm_stderr) && p.P_norm_stderr > 0);
  // An analysis file without the attributes, as written before them.
  {
    const sph::h5::File f = sph::h5::File::open(prefix + ".h5", true);
    for (const auto& [law, fit] : fits) {
      const sph::h5::Group g = f.open_group(std::string("fits/") + law);
      g.delete_attribute("covariance");
      g.delete_attribute("covariance_parameters");
    }
  }
  const sph::ScalingLaws old = sph::load_scaling_laws(prefix + ".h5");
  EXPECT_TRUE(old.eq19_fit.covariance.empty());
  const sph::Prediction q = sph::predict(old, kCrossover);
  EXPECT_EQ(q.diagonal_only.size(), 4u);
  EXPECT_NE(q.warnings.back().find("correlations unknown: diagonal errors only"), std::string::npos);
  EXPECT_SAME_BITS(q.P_norm, p.P_norm);
  EXPECT_NE(q.P_norm_stderr, p.P_norm_stderr);
}

// The output shows "value ± error" for each law-based quantity and no error for the interpolated one.
TEST(PredictErrors, OutputShowsValuePlusMinusError) {
  const sph::ScalingLaws L = known_laws(0.01);
  const sph::Prediction p = sph::predict(L, kDefaultCase);
  const std::string out = sph::format_prediction(p, kDefaultCase, L);
  for (const auto& [v, e] : {std::pair{p.P_norm, p.P_norm_stderr}, {p.P_tot, p.P_tot_stderr},
                             {p.density_error, p.density_error_stderr}, {p.I, p.I_stderr},
                             {p.eta_pot_over_eta0, p.eta_pot_stderr}, {p.eta_kin_over_eta0, p.eta_kin_stderr},
                             {p.pot_ratio, p.pot_ratio_stderr}})
    EXPECT_NE(out.find("= " + sph::with_error(v, e)), std::string::npos) << v << " ± " << e << "\n" << out;
  ASSERT_TRUE(std::isfinite(p.diss_deviation));
  EXPECT_NE(out.find(fmt::format("= {:.4g}  (no error estimate: interpolated", p.diss_deviation)), std::string::npos)
      << out;
  // A law without a finite covariance (dof = 0): the value, and "error unknown".
  sph::ScalingLaws nan_cov = L;
  nan_cov.eq19_fit.covariance.assign(9, std::numeric_limits<double>::quiet_NaN());
  const sph::Prediction q = sph::predict(nan_cov, kDefaultCase);
  EXPECT_TRUE(std::isnan(q.P_norm_stderr) && std::isnan(q.eta_kin_stderr));
  EXPECT_NE(sph::format_prediction(q, kDefaultCase, nan_cov).find(fmt::format("= {:.4g} (error unknown)", q.P_norm)),
            std::string::npos);
}

}  // namespace

// Used by test_analysis.cpp: the two forms of one analysis give the same laws and the same predictions.
namespace sph::test {
void expect_same_laws_and_predictions(const ScalingLaws& a, const ScalingLaws& b, const PredictInput& in) {
  expect_same_laws(a, b);
  expect_same_prediction(predict(a, in), predict(b, in));
}
}  // namespace sph::test

// `sphshear predict` refuses a case no weakly compressible SPH fluid can be, with one line, instead of printing
// infinities: inputs that are not finite, Re or Ma that overflow, and Ma >= 1.
TEST(PredictErrors, NonPhysicalInputsAreRefusedWithOneLine) {
  const sph::ScalingLaws ref = sph::reference_scaling_laws();
  const sph::PredictInput paper{1e-4, 1000.0, 0.1, 400.0};
  const sph::Prediction ok = sph::predict(ref, paper);
  EXPECT_NEAR(ok.Re, 0.1, 1e-15);
  EXPECT_TRUE(std::isfinite(ok.P_norm) && std::isfinite(ok.density_error));
  auto message = [&](sph::PredictInput in) {
    try {
      sph::predict(ref, in);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  sph::PredictInput in = paper;
  in.spacing = 1e300;  // Re overflows
  EXPECT_NE(message(in).find("not finite"), std::string::npos) << message(in);
  in = paper;
  in.B = 1e-300;  // c_s -> 0: Ma ~ 1e150
  EXPECT_NE(message(in).find(">= 1"), std::string::npos) << message(in);
  in = paper;
  in.B = 0.3;  // Ma = 1000 * 1e-4 / sqrt(7 * 0.3 / 1000) = 2.18
  EXPECT_NE(message(in).find("Ma = shear rate * s / c_s = 2.18 >= 1"), std::string::npos) << message(in);
  in = paper;
  in.shear_rate = std::numeric_limits<double>::infinity();
  EXPECT_EQ(message(in), "shear rate = inf is not a finite number > 0");
  in = paper;
  in.eta0 = -1.0;
  EXPECT_EQ(message(in), "eta0 = -1 is not a finite number > 0");
  for (const std::string& m : {message(paper), message(in)}) EXPECT_EQ(m.find('\n'), std::string::npos);
}
