// The TOML form of the scaling laws (predict.hpp): a bit-exact round trip, the embedded reference laws, the
// rejection of unknown keys, and predictions that do not depend on which form the laws were read from.
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <limits>
#include <string>

#include <gtest/gtest.h>

#include "analysis.hpp"
#include "config.hpp"
#include "predict.hpp"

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
                      {a.diss_deviation, b.diss_deviation}})
    EXPECT_SAME_BITS(x, y);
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
  L.eq16_fit = {7, 6, 5.000000000000001, 0.65919589417171, ""};
  L.has_eq17 = false;  // absent: its parameters keep their defaults
  L.eq17_fit.note = "fit did not converge (\"b\" ran off: \\ tab\t, newline\n, ü)";
  L.has_eq18 = true;
  L.mu_s = -0.0;
  L.mu_s_stderr = 4.9406564584124654e-324;
  L.I0 = 1e300;
  L.I0_stderr = 2.2250738585072014e-308;
  L.eq18_fit = {3, 1, 7.583558142343556, 0.005890305834438576, ""};
  L.has_eq19 = true;
  L.beta_inert = 29.638241292037446;
  L.beta_inert_stderr = std::numeric_limits<double>::quiet_NaN();
  L.beta_int = 0.07340550720137443;
  L.beta_int_stderr = std::numeric_limits<double>::infinity();
  L.m_int = 2.0 / 3.0;
  L.m_int_stderr = 1e-17;
  L.x_c = 0.014466784309252058;
  L.x_c_stderr = -std::numeric_limits<double>::infinity();
  L.eq19_fit = {3, 0, 0.0, std::numeric_limits<double>::quiet_NaN(), ""};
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

}  // namespace

// Used by test_analysis.cpp: the two forms of one analysis give the same laws and the same predictions.
namespace sph::test {
void expect_same_laws_and_predictions(const ScalingLaws& a, const ScalingLaws& b, const PredictInput& in) {
  expect_same_laws(a, b);
  expect_same_prediction(predict(a, in), predict(b, in));
}
}  // namespace sph::test
