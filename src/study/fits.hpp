// Weighted nonlinear least squares (Levenberg–Marquardt) with parameter covariance and goodness of fit, and
// the fits of the paper's scaling laws (Eqs. 16–19, laws/laws.hpp, in the forms declared there) and of the
// S_diss pressure threshold. docs/analysis.md describes the models, the uncertainties and the definitions for
// users.
//
// Everything here runs on the host. The dense linear algebra (normal matrix, damped solves, covariance) uses
// Kokkos Kernels' KokkosBatched serial kernels on unmanaged host Views (no Kokkos allocation or dispatch),
// so the functions work with or without an initialised Kokkos.
#pragma once

#include <functional>
#include <limits>
#include <string>
#include <vector>

namespace sph::fit {

// ---- Goodness of fit ---------------------------------------------------------------------------------

// Regularised upper incomplete gamma function Q(a, x) = Gamma(a, x) / Gamma(a) for a > 0, x >= 0
// (series for x < a + 1, continued fraction otherwise). NaN for other arguments.
double regularized_gamma_q(double a, double x);

// Probability that a chi-square variable with `dof` degrees of freedom exceeds `chi2`:
// Q(dof/2, chi2/2). NaN for dof <= 0 or chi2 < 0 or NaN.
double chi2_p_value(double chi2, int dof);

// ---- Generic weighted nonlinear least squares ------------------------------------------------------------

// A fitted parameter. Free when both bounds are infinite. With bounds the solver works in an unbounded
// internal variable q (lower only: p = lower + exp(q); upper only: p = upper - exp(q); both:
// p = lower + (upper - lower) / (1 + exp(-q))), so p stays strictly inside. The covariance is always that of
// p itself. The initial value must be finite and strictly inside the bounds.
struct Parameter {
  std::string name;
  double initial = 0.0;
  double lower = -std::numeric_limits<double>::infinity();
  double upper = std::numeric_limits<double>::infinity();

  static Parameter free(std::string name, double initial);
  static Parameter positive(std::string name, double initial);  // lower = 0 (fit of log p)
  static Parameter bounded(std::string name, double initial, double lower, double upper);
};

// y = f(x; p). `gradient` (optional) writes df/dp_j for all j into dfdp (already sized to p.size());
// without it the solver uses central differences. `dfdx` (optional) is df/dx, used only by
// fit_effective_variance (central differences in x without it).
struct Model {
  std::function<double(double x, const std::vector<double>& p)> f;
  std::function<void(double x, const std::vector<double>& p, std::vector<double>& dfdp)> gradient;
  std::function<double(double x, const std::vector<double>& p)> dfdx;
};

struct Options {
  int max_iterations = 200;      // Jacobian evaluations
  double lambda0 = 1e-3;         // initial damping, relative to the diagonal of J^T W J
  double xtol = 1e-10;           // converged when every |dq_j| <= xtol (|q_j| + 1/sqrt((J^T W J)_jj))
  double ftol = 1e-14;           // ... or chi2 decreased by less than ftol * chi2
  double gtol = 1e-10;           // ... or max_j |cos(angle(residual, column j of J))| <= gtol
  double fd_step = 1e-6;         // central-difference step relative to |p_j| (absolute when p_j = 0)
};

// Result of a fit. Matrices are row-major n_par x n_par.
struct FitResult {
  std::vector<std::string> names;
  std::vector<double> values;
  // (J^T W J)^-1 at the optimum with W = diag(1/sigma_y^2), J = df/dp: the covariance if the sigma_y are the
  // true standard errors.
  std::vector<double> covariance;
  // covariance * chi2/dof: the covariance when the sigma_y are only right up to a common factor (NaN for
  // dof = 0). This is the headline one (see docs/analysis.md).
  std::vector<double> covariance_scaled;
  std::vector<double> stderr_;          // sqrt(diag(covariance_scaled)): headline standard errors
  std::vector<double> stderr_unscaled;  // sqrt(diag(covariance))
  double chi2 = 0.0;
  int dof = 0;                          // n_points - n_par
  double reduced_chi2 = 0.0;            // chi2/dof (NaN for dof = 0)
  double p_value = 0.0;                 // chi2_p_value(chi2, dof)
  int n_points = 0;
  int iterations = 0;                   // Jacobian evaluations
  bool converged = false;
  std::string message;                  // how the iteration ended

  double cov(int i, int j) const { return covariance[static_cast<std::size_t>(i) * values.size() + j]; }
  double cov_scaled(int i, int j) const {
    return covariance_scaled[static_cast<std::size_t>(i) * values.size() + j];
  }
};

// Minimises chi2 = sum_i ((y_i - f(x_i; p)) / sigma_y_i)^2 by Levenberg–Marquardt: each step solves the
// damped normal equations (J^T W J + lambda diag(J^T W J)) dq = J^T W r (in the internal variables q, after
// scaling to unit diagonal). Throws std::invalid_argument for bad input (sizes, fewer points than
// parameters, non-finite x/y, sigma_y not finite and > 0, initial values outside their bounds, a model that is
// not finite at the initial values or a parameter that has no effect on it there). A fit that does not
// converge (max_iterations reached, chi2 not decreasing, a parameter running off to where it has no effect)
// is returned with converged = false and the reason in `message`; a covariance that does not exist (singular
// normal matrix at the end) is NaN.
FitResult levenberg_marquardt(const Model& model, const std::vector<double>& x, const std::vector<double>& y,
                              const std::vector<double>& sigma_y, const std::vector<Parameter>& parameters,
                              const Options& options = {});

// Errors in both variables by effective variance: repeats the fit with
// sigma_eff_i^2 = sigma_y_i^2 + (df/dx(x_i; p))^2 sigma_x_i^2 at the current p until p changes by less than
// tol (|p_j| + stderr_unscaled_j), at most max_outer times. sigma_x must be finite and >= 0. The result is
// that of the last fit; `outer_iterations` (if not null) receives the number of fits.
FitResult fit_effective_variance(const Model& model, const std::vector<double>& x,
                                 const std::vector<double>& sigma_x, const std::vector<double>& y,
                                 const std::vector<double>& sigma_y, const std::vector<Parameter>& parameters,
                                 const Options& options = {}, int max_outer = 50, double tol = 1e-10,
                                 int* outer_iterations = nullptr);

// ---- The paper's fits -----------------------------------------------------------------------------------
//
// Inputs are per-run values with their standard errors, in plain arrays of equal length. Optional x errors
// (sigma_x) may be left empty (x exact). Points with a non-finite value or error, a non-positive y error, a
// negative x error, or a non-positive value where the model needs a logarithm (or divides by it) are
// skipped and counted in n_skipped. Fewer usable points than parameters throw std::invalid_argument.

// A fitted quantity: value, headline (chi2/dof-scaled) standard error, and the standard error from the
// sigma_y alone.
struct FitParameter {
  double value = 0.0;
  double stderr_ = 0.0;
  double stderr_unscaled = 0.0;
};

// Eq. 16: P_tot/Sigma_stiff = k (rho/rho0 - 1) [+ c]. The paper: k = 1, no intercept.
struct Eq16Options {
  bool intercept = false;  // also fit an offset c (e.g. for the resting pressure of the packed state)
  Options lm;
};
struct Eq16Fit {
  FitParameter k;
  FitParameter intercept;  // 0 +- 0 unless Eq16Options::intercept
  FitResult fit;
  int outer_iterations = 0;  // effective-variance refits
  int n_used = 0, n_skipped = 0;
};
// x = rho/rho0 - 1 with sigma_x, y = P_tot/Sigma_stiff with sigma_y. Errors in both variables via the
// effective variance sigma_eff^2 = sigma_y^2 + k^2 sigma_x^2 (iterated); sigma_x may be empty.
Eq16Fit fit_eq16_pressure_density(const std::vector<double>& density_deviation,
                                  const std::vector<double>& density_deviation_err,
                                  const std::vector<double>& pressure, const std::vector<double>& pressure_err,
                                  const Eq16Options& options = {});

// Eq. 17: |S_kin/Sigma_shear| = a (Re/I)^b, fitted as log|y| = log a + b log x with
// sigma_log = sigma_y/|y| (and the effective variance b^2 (sigma_x/x)^2 when x errors are given). The paper:
// b ~ 2.
struct Eq17Fit {
  FitParameter a, b;
  FitResult fit;  // parameters (a, b); chi2 in log space
  int outer_iterations = 0;
  int n_used = 0, n_skipped = 0;
};
// x = Re/I (> 0), y = S_kin/Sigma_shear (its sign is dropped; 0 is skipped).
Eq17Fit fit_eq17_kinetic_stress(const std::vector<double>& re_over_i, const std::vector<double>& re_over_i_err,
                                const std::vector<double>& s_kin, const std::vector<double>& s_kin_err,
                                const Options& options = {});

// Eq. 18: S_pot/P_tot = mu_s + (1 - mu_s)/(I0/J + 1), J = P_tot/Sigma_stiff = (Ma/I)^2, mu_2 = 1 fixed.
struct Eq18Fit {
  FitParameter mu_s, I0;
  FitResult fit;  // parameters (mu_s, I0)
  int outer_iterations = 0;
  int n_used = 0, n_skipped = 0;
};
// x = J (> 0), y = S_pot/P_tot.
Eq18Fit fit_eq18_potential_stress(const std::vector<double>& J, const std::vector<double>& J_err,
                                  const std::vector<double>& ratio, const std::vector<double>& ratio_err,
                                  const Options& options = {});

// Eq. 19: P_tot/Sigma_stiff = ((beta_inert x^2)^-1 + (beta_int x^m_int)^-1)^-1, x = Ma/Re^(1/2), fitted in
// log y with sigma_log = sigma_y/y and positive beta_inert, beta_int. The crossover x_c, where the branches
// are equal, is (beta_int/beta_inert)^(1/(2 - m_int)), its error propagated from the covariance. The paper:
// m_int ~ 2/3, x_c ~ 3e-3.
struct Eq19Fit {
  FitParameter beta_inert, beta_int, m_int, x_c;
  FitResult fit;  // parameters (beta_inert, beta_int, m_int); chi2 in log space
  int n_used = 0, n_skipped = 0;
};
// x = Ma/Re^(1/2) (> 0, exact), y = P_tot/Sigma_stiff (> 0).
Eq19Fit fit_eq19_pressure(const std::vector<double>& x, const std::vector<double>& pressure,
                          const std::vector<double>& pressure_err, const Options& options = {});

// The pressure below which S_diss/Sigma_shear stays within `tolerance` of 1. Points are sorted by
// pressure; a point deviates when |S_diss/Sigma_shear - 1| > tolerance + n_sigma * error. The first
// deviating point in pressure order and the point before it bracket the threshold, which is their geometric
// mean. Points with a non-finite or non-positive pressure, a non-finite ratio, or an error that is not
// finite and >= 0 are skipped.
struct ThresholdOptions {
  double tolerance = 0.005;
  double n_sigma = 2.0;
};
enum class ThresholdStatus {
  bracketed,    // threshold = sqrt(lower * upper)
  all_within,   // no point deviates: the threshold is above the largest pressure (lower = it, upper = inf)
  none_within,  // the lowest-pressure point already deviates (lower = 0, upper = its pressure)
  no_data,      // no usable point
};
struct DissipativeThreshold {
  ThresholdStatus status = ThresholdStatus::no_data;
  double threshold = std::numeric_limits<double>::quiet_NaN();  // NaN unless bracketed
  double lower = std::numeric_limits<double>::quiet_NaN();      // last pressure before the first deviation
  double upper = std::numeric_limits<double>::quiet_NaN();      // pressure of the first deviating point
  int first_deviating = -1;  // index (into the input arrays) of the first deviating point, -1 if none
  int n_within_above = 0;    // points above `upper` that are back within the band (non-monotone data)
  int n_used = 0, n_skipped = 0;
};
// pressure = P_tot/Sigma_stiff, s_diss = S_diss/Sigma_shear and its standard error.
DissipativeThreshold dissipative_threshold(const std::vector<double>& pressure, const std::vector<double>& s_diss,
                                           const std::vector<double>& s_diss_err,
                                           const ThresholdOptions& options = {});

// Inline, so that naming a status needs no Kokkos Kernels (fits.cpp).
inline const char* to_string(ThresholdStatus status) {
  switch (status) {
    case ThresholdStatus::bracketed: return "bracketed";
    case ThresholdStatus::all_within: return "all_within";
    case ThresholdStatus::none_within: return "none_within";
    case ThresholdStatus::no_data: return "no_data";
  }
  return "unknown";
}

}  // namespace sph::fit
