// Tests of the fitting library (src/study/fits.hpp): the chi-square p-value, the Levenberg–Marquardt solver (values,
// covariance, goodness of fit, bad input), the fits of the paper's Eqs. 16–19 on synthetic data with known
// parameters and noise, and the S_diss threshold on a constructed data set.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "study/fits.hpp"
#include "test_util.hpp"

namespace {

namespace fit = sph::fit;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kPi = 3.14159265358979323846;

// Standard normal numbers from std::mt19937_64 (specified bit for bit by the C++ standard) through our own
// Box–Muller transform, so the data are the same on every platform (up to libm rounding of log/cos/sin).
class Gaussian {
 public:
  explicit Gaussian(std::uint64_t seed) : gen_(seed) {}
  double operator()() {
    if (have_spare_) {
      have_spare_ = false;
      return spare_;
    }
    const double u1 = uniform(), u2 = uniform();
    const double r = std::sqrt(-2.0 * std::log(u1));
    spare_ = r * std::sin(2.0 * kPi * u2);
    have_spare_ = true;
    return r * std::cos(2.0 * kPi * u2);
  }

 private:
  double uniform() { return (static_cast<double>(gen_() >> 11) + 0.5) * 0x1.0p-53; }  // in (0, 1)
  std::mt19937_64 gen_;
  double spare_ = 0.0;
  bool have_spare_ = false;
};

std::vector<double> logspace(double lo, double hi, int n) {
  std::vector<double> v(n);
  for (int i = 0; i < n; ++i) v[i] = std::exp(std::log(lo) + (std::log(hi) - std::log(lo)) * i / (n - 1));
  return v;
}

using sph::test::error_of;

#define EXPECT_CONTAINS(text, part)                                  \
  EXPECT_NE(std::string(text).find(part), std::string::npos)         \
      << "'" << (text) << "' does not contain '" << (part) << "'"

#define EXPECT_REL(actual, expected, rel) EXPECT_NEAR(actual, expected, (rel) * std::fabs(expected))

// Ensemble check over many seeds: the estimates scatter around the truth by about their reported error.
struct Ensemble {
  std::vector<double> est, err, err_unscaled;
  void add(const fit::FitParameter& p) {
    est.push_back(p.value);
    err.push_back(p.stderr_);
    err_unscaled.push_back(p.stderr_unscaled);
  }
  static double mean(const std::vector<double>& v) {
    double s = 0.0;
    for (double x : v) s += x;
    return s / static_cast<double>(v.size());
  }
  double spread() const {
    const double m = mean(est);
    double s = 0.0;
    for (double x : est) s += (x - m) * (x - m);
    return std::sqrt(s / static_cast<double>(est.size() - 1));
  }
  // What every ensemble must satisfy: estimates unbiased within 3 standard errors of their mean, reported errors
  // (plain and scaled) equal to the actual scatter within a factor 1.5, at most 2 of the fits off by > 3 errors.
  void check(const char* name, double truth) const {
    const double n = static_cast<double>(est.size());
    const double sd = spread();
    EXPECT_NEAR(mean(est), truth, 3.0 * sd / std::sqrt(n)) << name << ": biased";
    const double ratio = sd / mean(err_unscaled), ratio_scaled = sd / mean(err);
    EXPECT_GT(ratio, 1.0 / 1.5) << name << ": spread " << sd << " vs error " << mean(err_unscaled);
    EXPECT_LT(ratio, 1.5) << name << ": spread " << sd << " vs error " << mean(err_unscaled);
    EXPECT_GT(ratio_scaled, 1.0 / 1.5) << name << ": spread " << sd << " vs scaled error " << mean(err);
    EXPECT_LT(ratio_scaled, 1.5) << name << ": spread " << sd << " vs scaled error " << mean(err);
    int outliers = 0;
    for (std::size_t i = 0; i < est.size(); ++i) outliers += std::fabs(est[i] - truth) > 3.0 * err[i];
    EXPECT_LE(outliers, 2) << name << ": fits off by more than 3 standard errors";
  }
};

constexpr int kSeeds = 50;

// ---- p-value ---------------------------------------------------------------------------------------------

TEST(FitPValue, KnownValues) {
  EXPECT_REL(fit::regularized_gamma_q(1.0, 1.0), std::exp(-1.0), 1e-14);
  for (double x : {1e-3, 0.1, 0.5, 2.0, 10.0, 50.0, 300.0}) EXPECT_REL(fit::regularized_gamma_q(1.0, x), std::exp(-x), 1e-13);
  // chi2 with 2 dof: Q = exp(-chi2/2); with 1 dof: erfc(sqrt(chi2/2)).
  for (double c : {0.01, 1.0, 2.0, 5.0, 30.0}) {
    EXPECT_REL(fit::chi2_p_value(c, 2), std::exp(-0.5 * c), 1e-13);
    EXPECT_REL(fit::chi2_p_value(c, 1), std::erfc(std::sqrt(0.5 * c)), 1e-12);
  }
  // Integer a: Q(n, x) = exp(-x) sum_{k<n} x^k/k!.
  for (int a : {2, 5, 20, 50})
    for (double x : {0.5, 3.0, 10.0, 25.0, 50.0, 80.0}) {
      double term = 1.0, sum = 0.0;
      for (int k = 0; k < a; ++k) {
        sum += term;
        term *= x / (k + 1);
      }
      EXPECT_REL(fit::regularized_gamma_q(a, x), std::exp(-x) * sum, 1e-11) << "a = " << a << ", x = " << x;
    }
  EXPECT_EQ(fit::regularized_gamma_q(3.5, 0.0), 1.0);
  EXPECT_EQ(fit::regularized_gamma_q(3.5, std::numeric_limits<double>::infinity()), 0.0);
  EXPECT_TRUE(std::isnan(fit::regularized_gamma_q(0.0, 1.0)));
  EXPECT_TRUE(std::isnan(fit::regularized_gamma_q(1.0, -1.0)));
  EXPECT_TRUE(std::isnan(fit::chi2_p_value(1.0, 0)));
  EXPECT_TRUE(std::isnan(fit::chi2_p_value(kNaN, 3)));
}

// ---- Levenberg–Marquardt -------------------------------------------------------------------------------------

fit::Model line_model(bool analytic) {
  fit::Model m;
  m.f = [](double x, const std::vector<double>& p) { return p[0] + p[1] * x; };
  if (analytic)
    m.gradient = [](double x, const std::vector<double>&, std::vector<double>& g) {
      g[0] = 1.0;
      g[1] = x;
    };
  return m;
}

TEST(FitLM, StraightLineMatchesClosedFormWeightedLeastSquares) {
  const std::vector<double> x{0.0, 1.0, 2.0, 3.5, 4.0, 6.0, 7.5};
  const std::vector<double> y{1.1, 2.9, 5.2, 8.1, 8.8, 13.4, 15.7};
  const std::vector<double> s{0.1, 0.2, 0.15, 0.3, 0.1, 0.25, 0.2};
  double S = 0, Sx = 0, Sxx = 0, Sy = 0, Sxy = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    const double w = 1.0 / (s[i] * s[i]);
    S += w;
    Sx += w * x[i];
    Sxx += w * x[i] * x[i];
    Sy += w * y[i];
    Sxy += w * x[i] * y[i];
  }
  const double det = S * Sxx - Sx * Sx;
  const double a = (Sxx * Sy - Sx * Sxy) / det, b = (S * Sxy - Sx * Sy) / det;
  double chi2 = 0.0;
  for (std::size_t i = 0; i < x.size(); ++i) chi2 += std::pow((y[i] - a - b * x[i]) / s[i], 2);

  for (bool analytic : {true, false}) {
    SCOPED_TRACE(analytic ? "analytic Jacobian" : "central differences");
    const double tol = analytic ? 1e-11 : 1e-8;
    const auto r = fit::levenberg_marquardt(line_model(analytic), x, y, s,
                                            {fit::Parameter::free("a", 0.0), fit::Parameter::free("b", 0.0)});
    EXPECT_TRUE(r.converged) << r.message;
    EXPECT_REL(r.values[0], a, tol);
    EXPECT_REL(r.values[1], b, tol);
    EXPECT_REL(r.cov(0, 0), Sxx / det, tol);
    EXPECT_REL(r.cov(1, 1), S / det, tol);
    EXPECT_REL(r.cov(0, 1), -Sx / det, tol);
    EXPECT_EQ(r.cov(0, 1), r.cov(1, 0));
    EXPECT_REL(r.chi2, chi2, 1e-10);
    EXPECT_EQ(r.dof, 5);
    EXPECT_EQ(r.n_points, 7);
    EXPECT_REL(r.reduced_chi2, chi2 / 5, 1e-10);
    EXPECT_EQ(r.p_value, fit::chi2_p_value(r.chi2, 5));
    EXPECT_REL(r.stderr_unscaled[1], std::sqrt(S / det), tol);
    EXPECT_REL(r.stderr_[1], std::sqrt(S / det) * std::sqrt(chi2 / 5), tol);
    EXPECT_REL(r.cov_scaled(0, 1), -Sx / det * chi2 / 5, tol);
    EXPECT_EQ(r.names, (std::vector<std::string>{"a", "b"}));
  }
}

TEST(FitLM, PositiveAndBoundedParametersAnalyticEqualsFiniteDifferences) {
  // y = A exp(-x/tau) + c, tau > 0, c in (-1, 1), started a factor 20 off in tau.
  fit::Model m;
  m.f = [](double x, const std::vector<double>& p) { return p[0] * std::exp(-x / p[1]) + p[2]; };
  const double A = 3.0, tau = 0.7, c = 0.2;
  std::vector<double> x, y, s;
  Gaussian g(7);
  for (int i = 0; i < 25; ++i) {
    x.push_back(0.2 * i);
    s.push_back(0.02);
    y.push_back(A * std::exp(-x.back() / tau) + c + 0.02 * g());
  }
  const std::vector<fit::Parameter> params{fit::Parameter::free("A", 1.0), fit::Parameter::positive("tau", 14.0),
                                           fit::Parameter::bounded("c", 0.0, -1.0, 1.0)};
  const auto fd = fit::levenberg_marquardt(m, x, y, s, params);
  m.gradient = [](double xi, const std::vector<double>& p, std::vector<double>& gr) {
    const double e = std::exp(-xi / p[1]);
    gr[0] = e;
    gr[1] = p[0] * e * xi / (p[1] * p[1]);
    gr[2] = 1.0;
  };
  const auto an = fit::levenberg_marquardt(m, x, y, s, params);
  ASSERT_TRUE(fd.converged) << fd.message;
  ASSERT_TRUE(an.converged) << an.message;
  for (int j = 0; j < 3; ++j) {
    EXPECT_REL(fd.values[j], an.values[j], 1e-7);
    EXPECT_REL(fd.stderr_unscaled[j], an.stderr_unscaled[j], 1e-5);
  }
  EXPECT_NEAR(an.values[0], A, 3 * an.stderr_[0]);
  EXPECT_NEAR(an.values[1], tau, 3 * an.stderr_[1]);
  EXPECT_NEAR(an.values[2], c, 3 * an.stderr_[2]);
  EXPECT_LT(an.iterations, 60);
}

TEST(FitLM, BadInputIsNamed) {
  const auto m = line_model(true);
  const std::vector<fit::Parameter> p2{fit::Parameter::free("a", 0.0), fit::Parameter::free("b", 0.0)};
  using IA = std::invalid_argument;
  auto lm = [&](std::vector<double> x, std::vector<double> y, std::vector<double> s,
                std::vector<fit::Parameter> p) { return fit::levenberg_marquardt(m, x, y, s, p); };
  EXPECT_CONTAINS(error_of<IA>([&] { lm({1.0}, {1.0}, {1.0}, p2); }), "1 data points for 2 parameters");
  EXPECT_CONTAINS(error_of<IA>([&] { lm({1, 2, 3}, {1, 2, 3}, {1, 0, 1}, p2); }), "sigma_y[1] = 0 is not a positive");
  EXPECT_CONTAINS(error_of<IA>([&] { lm({1, 2, 3}, {1, 2, 3}, {1, 1, -2}, p2); }), "sigma_y[2] = -2");
  EXPECT_CONTAINS(error_of<IA>([&] { lm({1, 2, 3}, {1, 2, 3}, {1, kNaN, 1}, p2); }), "sigma_y[1] = nan");
  EXPECT_CONTAINS(error_of<IA>([&] { lm({1, 2, 3}, {1, kNaN, 3}, {1, 1, 1}, p2); }), "y[1] = nan is not finite");
  EXPECT_CONTAINS(error_of<IA>([&] { lm({kNaN, 2, 3}, {1, 2, 3}, {1, 1, 1}, p2); }), "x[0] = nan is not finite");
  EXPECT_CONTAINS(error_of<IA>([&] { lm({1, 2, 3}, {1, 2}, {1, 1, 1}, p2); }), "different lengths (3, 2, 3)");
  EXPECT_CONTAINS(error_of<IA>([&] { lm({1, 2, 3}, {1, 2, 3}, {1, 1, 1}, {}); }), "no parameters");
  EXPECT_CONTAINS(error_of<IA>([&] {
                    lm({1, 2, 3}, {1, 2, 3}, {1, 1, 1},
                       {fit::Parameter::positive("a", 0.0), fit::Parameter::free("b", 0.0)});
                  }),
                  "parameter 'a': initial value 0 is not inside (0, inf)");
  EXPECT_CONTAINS(error_of<IA>([&] {
                    lm({1, 2, 3}, {1, 2, 3}, {1, 1, 1},
                       {fit::Parameter::bounded("a", 0.5, 1.0, 0.0), fit::Parameter::free("b", 0.0)});
                  }),
                  "lower bound 1 is not below upper bound 0");
  EXPECT_CONTAINS(error_of<IA>([&] { fit::levenberg_marquardt(fit::Model{}, {1, 2}, {1, 2}, {1, 1}, p2); }),
                  "no function f");
  // A model that is not finite at the start, and a parameter without effect.
  fit::Model logm;
  logm.f = [](double x, const std::vector<double>& p) { return std::log(x - p[0]); };
  EXPECT_CONTAINS(error_of<IA>([&] {
                    fit::levenberg_marquardt(logm, {1, 2, 3}, {0, 0, 0}, {1, 1, 1}, {fit::Parameter::free("c", 2.5)});
                  }),
                  "not finite at the initial parameters (point 0, x = 1)");
  fit::Model flat;
  flat.f = [](double x, const std::vector<double>& p) { return p[0] * x; };
  EXPECT_CONTAINS(error_of<IA>([&] {
                    fit::levenberg_marquardt(flat, {1, 2, 3}, {1, 2, 3}, {1, 1, 1},
                                             {fit::Parameter::free("k", 0.5), fit::Parameter::free("unused", 1.0)});
                  }),
                  "parameter 'unused' = 1 has no effect on the model");
  // The paper fits name themselves.
  EXPECT_CONTAINS(error_of<IA>([&] { fit::fit_eq19_pressure({1e-3, 1e-2}, {1e-6, 1e-5}, {1e-7, 1e-6}); }),
                  "fit_eq19_pressure: 2 usable points (0 skipped) for 3 parameters");
  EXPECT_CONTAINS(error_of<IA>([&] { fit::fit_eq17_kinetic_stress({1, 2}, {}, {1, 2, 3}, {1, 1, 1}); }),
                  "fit_eq17_kinetic_stress: the input arrays have different lengths");
  EXPECT_CONTAINS(error_of<IA>([&] { fit::dissipative_threshold({1e-3}, {1.0}, {}); }),
                  "dissipative_threshold: pressure, s_diss and s_diss_err have different lengths (1, 1, 0)");
}

// ---- Eq. 16 ---------------------------------------------------------------------------------------------------

struct Eq16Data {
  std::vector<double> x, sx, y, sy;
};
Eq16Data eq16_data(double k, double c, double noise, std::uint64_t seed) {
  Gaussian g(seed);
  Eq16Data d;
  for (double xt : logspace(1e-5, 1e-2, 30)) {
    const double yt = k * xt + c;
    d.sx.push_back(0.02 * xt);
    d.sy.push_back(0.02 * std::fabs(yt));
    d.x.push_back(xt + noise * d.sx.back() * g());
    d.y.push_back(yt + noise * d.sy.back() * g());
  }
  return d;
}

TEST(FitEq16, NoiseFreeRecoversSlope) {
  const auto d = eq16_data(1.0, 0.0, 0.0, 1);
  const auto r = fit::fit_eq16_pressure_density(d.x, d.sx, d.y, d.sy);
  EXPECT_TRUE(r.fit.converged) << r.fit.message;
  EXPECT_REL(r.k.value, 1.0, 1e-8);
  EXPECT_EQ(r.n_used, 30);
  EXPECT_EQ(r.n_skipped, 0);
  EXPECT_EQ(r.intercept.value, 0.0);
  const auto d2 = eq16_data(0.97, 2e-5, 0.0, 1);
  const auto r2 = fit::fit_eq16_pressure_density(d2.x, d2.sx, d2.y, d2.sy, {true, {}});
  EXPECT_REL(r2.k.value, 0.97, 1e-8);
  EXPECT_REL(r2.intercept.value, 2e-5, 1e-8);
}

TEST(FitEq16, ErrorsInBothVariablesOverSeeds) {
  Ensemble k;
  double mean_red = 0.0;
  for (int seed = 1; seed <= kSeeds; ++seed) {
    const auto d = eq16_data(1.0, 0.0, 1.0, seed);
    const auto r = fit::fit_eq16_pressure_density(d.x, d.sx, d.y, d.sy);
    ASSERT_TRUE(r.fit.converged) << r.fit.message;
    if (seed == 1) {
      EXPECT_NEAR(r.k.value, 1.0, 3.0 * r.k.stderr_);
      EXPECT_GT(r.outer_iterations, 1);
      EXPECT_EQ(r.fit.dof, 29);
      // sigma_eff = sqrt(sigma_y^2 + k^2 sigma_x^2): about sqrt(2) x 2 % of y here, so the plain error of k is
      // about 2.83 % / sqrt(30).
      EXPECT_NEAR(r.k.stderr_unscaled, 0.02 * std::sqrt(2.0) / std::sqrt(30.0), 0.1 * r.k.stderr_unscaled);
    }
    k.add(r.k);
    mean_red += r.fit.reduced_chi2 / kSeeds;
  }
  k.check("k", 1.0);
  EXPECT_NEAR(mean_red, 1.0, 0.15);
}

// ---- Eq. 17 ---------------------------------------------------------------------------------------------------

struct XYData {
  std::vector<double> x, sx, y, sy;
};
XYData eq17_data(double a, double b, double noise, std::uint64_t seed, bool x_errors = false) {
  Gaussian g(seed);
  XYData d;
  for (double xt : logspace(1e-2, 1e2, 30)) {
    const double yt = a * std::pow(xt, b);
    d.sy.push_back(0.03 * yt);
    d.sx.push_back(x_errors ? 0.01 * xt : 0.0);
    d.x.push_back(xt + noise * d.sx.back() * g());
    d.y.push_back(yt + noise * d.sy.back() * g());
  }
  return d;
}

TEST(FitEq17, NoiseFreeRecoversPowerLaw) {
  const auto d = eq17_data(0.05, 2.0, 0.0, 1);
  const auto r = fit::fit_eq17_kinetic_stress(d.x, {}, d.y, d.sy);
  EXPECT_TRUE(r.fit.converged) << r.fit.message;
  EXPECT_REL(r.a.value, 0.05, 1e-8);
  EXPECT_REL(r.b.value, 2.0, 1e-8);
  // The sign of S_kin is dropped; zeros, non-positive Re/I and NaN are skipped and counted.
  auto x = d.x, y = d.y, sy = d.sy;
  for (auto& v : y) v = -v;
  x.push_back(-1.0), y.push_back(1.0), sy.push_back(0.1);
  x.push_back(1.0), y.push_back(0.0), sy.push_back(0.1);
  x.push_back(2.0), y.push_back(kNaN), sy.push_back(0.1);
  x.push_back(3.0), y.push_back(1.0), sy.push_back(0.0);
  const auto r2 = fit::fit_eq17_kinetic_stress(x, {}, y, sy);
  EXPECT_EQ(r2.n_used, 30);
  EXPECT_EQ(r2.n_skipped, 4);
  EXPECT_REL(r2.b.value, 2.0, 1e-8);
}

TEST(FitEq17, NoisyOverSeeds) {
  Ensemble a, b;
  for (int seed = 1; seed <= kSeeds; ++seed) {
    const auto d = eq17_data(0.05, 2.0, 1.0, 100 + seed);
    const auto r = fit::fit_eq17_kinetic_stress(d.x, {}, d.y, d.sy);
    ASSERT_TRUE(r.fit.converged) << r.fit.message;
    if (seed == 1) {
      EXPECT_NEAR(r.a.value, 0.05, 3.0 * r.a.stderr_);
      EXPECT_NEAR(r.b.value, 2.0, 3.0 * r.b.stderr_);
    }
    a.add(r.a);
    b.add(r.b);
  }
  a.check("a", 0.05);
  b.check("b", 2.0);
}

TEST(FitEq17, XErrorsByEffectiveVariance) {
  // 1 % in x counts as 2 % in y for b = 2: sigma_eff = sqrt(3^2 + 2^2) % = 3.6 %.
  Ensemble b;
  for (int seed = 1; seed <= kSeeds; ++seed) {
    const auto d = eq17_data(0.05, 2.0, 1.0, 200 + seed, true);
    const auto r = fit::fit_eq17_kinetic_stress(d.x, d.sx, d.y, d.sy);
    ASSERT_TRUE(r.fit.converged) << r.fit.message;
    b.add(r.b);
  }
  b.check("b", 2.0);
  const auto d = eq17_data(0.05, 2.0, 1.0, 201, true);
  const auto with = fit::fit_eq17_kinetic_stress(d.x, d.sx, d.y, d.sy);
  const auto without = fit::fit_eq17_kinetic_stress(d.x, {}, d.y, d.sy);
  EXPECT_NEAR(with.b.stderr_unscaled / without.b.stderr_unscaled, std::sqrt(13.0) / 3.0, 0.02);
}

// ---- Eq. 18 ---------------------------------------------------------------------------------------------------

XYData eq18_data(double mu_s, double i0, double noise, std::uint64_t seed) {
  Gaussian g(seed);
  XYData d;
  for (double j : logspace(1e-6, 1e-1, 30)) {
    d.x.push_back(j);
    d.sy.push_back(0.01);
    d.y.push_back(mu_s + (1.0 - mu_s) / (i0 / j + 1.0) + noise * 0.01 * g());
  }
  return d;
}

TEST(FitEq18, NoiseFreeRecoversMuSAndI0) {
  const auto d = eq18_data(0.3, 2e-3, 0.0, 1);
  const auto r = fit::fit_eq18_potential_stress(d.x, {}, d.y, d.sy);
  EXPECT_TRUE(r.fit.converged) << r.fit.message;
  EXPECT_REL(r.mu_s.value, 0.3, 1e-8);
  EXPECT_REL(r.I0.value, 2e-3, 1e-8);
  EXPECT_EQ(r.fit.names, (std::vector<std::string>{"mu_s", "I0"}));
}

TEST(FitEq18, NoisyOverSeeds) {
  Ensemble mu, i0;
  for (int seed = 1; seed <= kSeeds; ++seed) {
    const auto d = eq18_data(0.3, 2e-3, 1.0, 300 + seed);
    const auto r = fit::fit_eq18_potential_stress(d.x, {}, d.y, d.sy);
    ASSERT_TRUE(r.fit.converged) << r.fit.message;
    if (seed == 1) {
      EXPECT_NEAR(r.mu_s.value, 0.3, 3.0 * r.mu_s.stderr_);
      EXPECT_NEAR(r.I0.value, 2e-3, 3.0 * r.I0.stderr_);
      EXPECT_GT(r.fit.p_value, 0.001);
    }
    mu.add(r.mu_s);
    i0.add(r.I0);
  }
  mu.check("mu_s", 0.3);
  i0.check("I0", 2e-3);
}

// ---- Eq. 19 ---------------------------------------------------------------------------------------------------

// beta_int/beta_inert = 4e-4 and m_int = 2/3 put the crossover at x_c = (4e-4)^(3/4) = 2.83e-3, near the paper's
// 3e-3, in the middle of x = 1e-4 .. 1e-1; P_tot/Sigma_stiff then spans 5e-9 .. 4e-5.
constexpr double kBetaInert = 0.5, kBetaInt = 2e-4, kMInt = 2.0 / 3.0;
const double kXc = std::pow(kBetaInt / kBetaInert, 1.0 / (2.0 - kMInt));

double eq19(double x) { return 1.0 / (1.0 / (kBetaInert * x * x) + 1.0 / (kBetaInt * std::pow(x, kMInt))); }

XYData eq19_data(double noise, std::uint64_t seed) {
  Gaussian g(seed);
  XYData d;
  for (double x : logspace(1e-4, 1e-1, 30)) {
    const double yt = eq19(x);
    d.x.push_back(x);
    d.sy.push_back(0.03 * yt);
    d.y.push_back(yt + noise * d.sy.back() * g());
  }
  return d;
}

TEST(FitEq19, NoiseFreeRecoversParametersAndCrossover) {
  const auto d = eq19_data(0.0, 1);
  const auto r = fit::fit_eq19_pressure(d.x, d.y, d.sy);
  EXPECT_TRUE(r.fit.converged) << r.fit.message;
  EXPECT_REL(r.beta_inert.value, kBetaInert, 1e-8);
  EXPECT_REL(r.beta_int.value, kBetaInt, 1e-8);
  EXPECT_REL(r.m_int.value, kMInt, 1e-8);
  EXPECT_REL(r.x_c.value, kXc, 1e-8);
  EXPECT_NEAR(kXc, 2.83e-3, 0.01e-3);
  // Both branches equal at x_c.
  EXPECT_REL(r.beta_inert.value * r.x_c.value * r.x_c.value, r.beta_int.value * std::pow(r.x_c.value, r.m_int.value),
             1e-12);
}

TEST(FitEq19, NoisyOverSeedsWithCrossoverError) {
  Ensemble bi, bt, m, xc;
  for (int seed = 1; seed <= kSeeds; ++seed) {
    const auto d = eq19_data(1.0, 400 + seed);
    const auto r = fit::fit_eq19_pressure(d.x, d.y, d.sy);
    ASSERT_TRUE(r.fit.converged) << r.fit.message;
    if (seed == 1) {
      EXPECT_NEAR(r.beta_inert.value, kBetaInert, 3.0 * r.beta_inert.stderr_);
      EXPECT_NEAR(r.beta_int.value, kBetaInt, 3.0 * r.beta_int.stderr_);
      EXPECT_NEAR(r.m_int.value, kMInt, 3.0 * r.m_int.stderr_);
      EXPECT_NEAR(r.x_c.value, kXc, 3.0 * r.x_c.stderr_);
      EXPECT_EQ(r.fit.dof, 27);
    }
    bi.add(r.beta_inert);
    bt.add(r.beta_int);
    m.add(r.m_int);
    xc.add(r.x_c);
  }
  bi.check("beta_inert", kBetaInert);
  bt.check("beta_int", kBetaInt);
  m.check("m_int", kMInt);
  xc.check("x_c", kXc);
}

TEST(FitEq19, SkipsUnusablePoints) {
  auto d = eq19_data(0.0, 1);
  d.x.push_back(0.0), d.y.push_back(1e-6), d.sy.push_back(1e-7);       // x = 0
  d.x.push_back(1e-3), d.y.push_back(-1e-6), d.sy.push_back(1e-7);     // negative pressure
  d.x.push_back(1e-3), d.y.push_back(1e-6), d.sy.push_back(kNaN);      // no error
  d.x.push_back(kNaN), d.y.push_back(1e-6), d.sy.push_back(1e-7);      // no x
  const auto r = fit::fit_eq19_pressure(d.x, d.y, d.sy);
  EXPECT_EQ(r.n_used, 30);
  EXPECT_EQ(r.n_skipped, 4);
  EXPECT_REL(r.m_int.value, kMInt, 1e-8);
}

TEST(FitEq19, FailureIsReportedNotThrown) {
  // Data on the intermediate branch only (crossover at 1e-6, below all x): beta_inert runs off to infinity.
  // The fit stops with converged = false, names the parameter and leaves the covariance NaN.
  std::vector<double> x, y, s;
  Gaussian g(3);
  const double bt = kBetaInert * std::pow(1e-6, 2.0 - kMInt);
  for (double xx : logspace(1e-4, 1e-1, 30)) {
    const double yt = 1.0 / (1.0 / (kBetaInert * xx * xx) + 1.0 / (bt * std::pow(xx, kMInt)));
    x.push_back(xx);
    s.push_back(0.03 * yt);
    y.push_back(yt * (1.0 + 0.03 * g()));
  }
  const auto r = fit::fit_eq19_pressure(x, y, s);
  EXPECT_FALSE(r.fit.converged);
  EXPECT_CONTAINS(r.fit.message, "parameter 'beta_inert'");
  EXPECT_TRUE(std::isnan(r.beta_inert.stderr_));
  EXPECT_NEAR(r.m_int.value, kMInt, 0.02);  // the branch that is there is still found

  fit::Options few;
  few.max_iterations = 1;
  const auto r1 = fit::fit_eq19_pressure(eq19_data(1.0, 5).x, eq19_data(1.0, 5).y, eq19_data(1.0, 5).sy, few);
  EXPECT_FALSE(r1.fit.converged);
  EXPECT_EQ(r1.fit.iterations, 1);
  EXPECT_CONTAINS(r1.fit.message, "no convergence in 1 iterations");
}

// ---- S_diss threshold ---------------------------------------------------------------------------------------

TEST(FitThreshold, ConstructedData) {
  // In pressure order: within, within, within, within (0.4 % with error 0.05 %), within (0.9 % but error 0.3 %:
  // 0.9 <= 0.5 + 2 x 0.3), within, within (0.45 %, exact), DEVIATES at 3e-3 (1.2 % > 0.5 + 2 x 0.2), back within
  // at 1e-2, deviates at 3e-2. Given shuffled, with three unusable points.
  struct P {
    double p, d, e;
  };
  const std::vector<P> pts{{1e-2, 1.004, 0.0}, {1e-6, 1.001, 0.001}, {3e-3, 1.012, 0.002}, {kNaN, 1.0, 0.001},
                           {3e-6, 0.998, 0.001}, {1e-4, 1.009, 0.003}, {3e-2, 1.05, 0.002}, {1e-5, 1.003, 0.001},
                           {-1e-4, 1.0, 0.001}, {3e-5, 1.004, 0.0005}, {3e-4, 0.997, 0.001}, {1e-3, 1.0045, 0.0},
                           {2e-3, 1.0, kNaN}};
  std::vector<double> p, d, e;
  for (const auto& x : pts) p.push_back(x.p), d.push_back(x.d), e.push_back(x.e);
  const auto t = fit::dissipative_threshold(p, d, e);
  EXPECT_EQ(t.status, fit::ThresholdStatus::bracketed) << fit::to_string(t.status);
  EXPECT_EQ(t.lower, 1e-3);
  EXPECT_EQ(t.upper, 3e-3);
  EXPECT_REL(t.threshold, std::sqrt(3e-6), 1e-15);
  EXPECT_EQ(t.first_deviating, 2);
  EXPECT_EQ(t.n_within_above, 1);
  EXPECT_EQ(t.n_used, 10);
  EXPECT_EQ(t.n_skipped, 3);

  // Without the error allowance the 0.9 % point at 1e-4 deviates first.
  const auto t0 = fit::dissipative_threshold(p, d, e, {0.005, 0.0});
  EXPECT_EQ(t0.status, fit::ThresholdStatus::bracketed);
  EXPECT_EQ(t0.lower, 3e-5);
  EXPECT_EQ(t0.upper, 1e-4);

  // All within, the first point deviating, nothing usable.
  const auto all = fit::dissipative_threshold({1e-5, 1e-4}, {1.001, 0.999}, {0.001, 0.001});
  EXPECT_EQ(all.status, fit::ThresholdStatus::all_within);
  EXPECT_EQ(all.lower, 1e-4);
  EXPECT_TRUE(std::isinf(all.upper));
  EXPECT_TRUE(std::isnan(all.threshold));
  const auto second = fit::dissipative_threshold({1e-5, 1e-4}, {1.001, 1.1}, {0.001, 0.001});
  EXPECT_EQ(second.status, fit::ThresholdStatus::bracketed);
  EXPECT_REL(second.threshold, std::sqrt(1e-9), 1e-15);
  const auto first = fit::dissipative_threshold({1e-4, 1e-5}, {1.001, 1.1}, {0.001, 0.001});
  EXPECT_EQ(first.status, fit::ThresholdStatus::none_within);
  EXPECT_EQ(first.lower, 0.0);
  EXPECT_EQ(first.upper, 1e-5);
  EXPECT_EQ(first.first_deviating, 1);
  EXPECT_EQ(first.n_within_above, 1);
  const auto empty = fit::dissipative_threshold({kNaN}, {1.0}, {0.1});
  EXPECT_EQ(empty.status, fit::ThresholdStatus::no_data);
  EXPECT_EQ(empty.n_skipped, 1);
}

}  // namespace
