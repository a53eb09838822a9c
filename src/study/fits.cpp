#include "study/fits.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <utility>

#include <Kokkos_Core.hpp>
#include <fmt/format.h>

// Kokkos Kernels, header-only use of the KokkosBatched serial dense kernels (present with the same interface
// in Kokkos Kernels 3.4 and 4.x). KokkosBatched::SerialGemv is not used: 4.x replaced it by a stub that aborts.
#include <KokkosBatched_Gemm_Decl.hpp>
#include <KokkosBatched_Gemm_Serial_Impl.hpp>
#include <KokkosBatched_LU_Decl.hpp>
#include <KokkosBatched_LU_Serial_Impl.hpp>
#include <KokkosBatched_Trsm_Decl.hpp>
#include <KokkosBatched_Trsm_Serial_Impl.hpp>
#include <KokkosBatched_Trsv_Decl.hpp>
#include <KokkosBatched_Trsv_Serial_Impl.hpp>
#include <KokkosBatched_Util.hpp>

#include "laws/laws.hpp"

namespace sph::fit {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// ---- Dense linear algebra on host Views (Kokkos Kernels) ------------------------------------------------
//
// Matrices live in std::vector<double>, row-major, and are handed to the kernels as unmanaged host Views.

using Unmanaged = Kokkos::MemoryTraits<Kokkos::Unmanaged>;
using MatrixView = Kokkos::View<double**, Kokkos::LayoutRight, Kokkos::HostSpace, Unmanaged>;
using ConstMatrixView = Kokkos::View<const double**, Kokkos::LayoutRight, Kokkos::HostSpace, Unmanaged>;
using VectorView = Kokkos::View<double*, Kokkos::LayoutRight, Kokkos::HostSpace, Unmanaged>;

namespace KB = KokkosBatched;

// C (m x k) = A^T B with A (n x m) and B (n x k).
void gemm_tn(const std::vector<double>& a, const std::vector<double>& b, int n, int m, int k,
             std::vector<double>& c) {
  c.assign(static_cast<std::size_t>(m) * k, 0.0);
  ConstMatrixView A(a.data(), n, m), B(b.data(), n, k);
  MatrixView C(c.data(), m, k);
  KB::SerialGemm<KB::Trans::Transpose, KB::Trans::NoTranspose, KB::Algo::Gemm::Unblocked>::invoke(1.0, A, B, 0.0,
                                                                                                C);
}

// In-place LU factorisation without pivoting (the matrices here are symmetric positive definite and scaled
// to unit diagonal, for which no pivoting is needed). Returns the smallest pivot, or NaN if a pivot is not
// finite; a matrix that is numerically SPD has all pivots > 0.
double lu_factor(std::vector<double>& a, int m) {
  MatrixView A(a.data(), m, m);
  KB::SerialLU<KB::Algo::LU::Unblocked>::invoke(A);
  double min_pivot = kInf;
  for (int i = 0; i < m; ++i) {
    const double d = a[static_cast<std::size_t>(i) * m + i];
    if (!std::isfinite(d)) return kNaN;
    min_pivot = std::min(min_pivot, d);
  }
  return min_pivot;
}

// Solves L U x = b in place (b becomes x) with the factors of lu_factor.
void lu_solve(std::vector<double>& lu, int m, std::vector<double>& b) {
  MatrixView A(lu.data(), m, m);
  VectorView B(b.data(), m);
  KB::SerialTrsv<KB::Uplo::Lower, KB::Trans::NoTranspose, KB::Diag::Unit, KB::Algo::Trsv::Unblocked>::invoke(1.0, A,
                                                                                                           B);
  KB::SerialTrsv<KB::Uplo::Upper, KB::Trans::NoTranspose, KB::Diag::NonUnit, KB::Algo::Trsv::Unblocked>::invoke(
      1.0, A, B);
}

// The inverse from the factors of lu_factor: solves L U X = I with two triangular solves.
std::vector<double> lu_inverse(std::vector<double>& lu, int m) {
  std::vector<double> inv(static_cast<std::size_t>(m) * m, 0.0);
  for (int i = 0; i < m; ++i) inv[static_cast<std::size_t>(i) * m + i] = 1.0;
  MatrixView A(lu.data(), m, m), X(inv.data(), m, m);
  KB::SerialTrsm<KB::Side::Left, KB::Uplo::Lower, KB::Trans::NoTranspose, KB::Diag::Unit,
                 KB::Algo::Trsm::Unblocked>::invoke(1.0, A, X);
  KB::SerialTrsm<KB::Side::Left, KB::Uplo::Upper, KB::Trans::NoTranspose, KB::Diag::NonUnit,
                 KB::Algo::Trsm::Unblocked>::invoke(1.0, A, X);
  return inv;
}

// ---- Parameter transforms ---------------------------------------------------------------------------------

struct Transform {
  enum Kind { none, lower, upper, both } kind = none;
  double lo = -kInf, hi = kInf;

  explicit Transform(const Parameter& p) : lo(p.lower), hi(p.upper) {
    const bool has_lo = std::isfinite(lo), has_hi = std::isfinite(hi);
    kind = has_lo && has_hi ? both : has_lo ? lower : has_hi ? upper : none;
  }
  double p_of(double q) const {
    switch (kind) {
      case lower: return lo + std::exp(q);
      case upper: return hi - std::exp(q);
      case both: return lo + (hi - lo) / (1.0 + std::exp(-q));
      default: return q;
    }
  }
  double q_of(double p) const {
    switch (kind) {
      case lower: return std::log(p - lo);
      case upper: return std::log(hi - p);
      case both: return std::log((p - lo) / (hi - p));
      default: return p;
    }
  }
  double dp_dq(double q) const {
    switch (kind) {
      case lower: return std::exp(q);
      case upper: return -std::exp(q);
      case both: {
        const double e = std::exp(-std::fabs(q));  // logistic derivative, symmetric in q
        return (hi - lo) * e / ((1.0 + e) * (1.0 + e));
      }
      default: return 1.0;
    }
  }
  bool inside(double p) const { return p > lo && p < hi; }
};

std::string bounds_text(const Parameter& p) { return fmt::format("({}, {})", p.lower, p.upper); }

// ---- The solver ---------------------------------------------------------------------------------------------

class Problem {
 public:
  Problem(const Model& model, const std::vector<double>& x, const std::vector<double>& y,
          const std::vector<double>& sigma, const std::vector<Parameter>& params, const Options& opt)
      : model_(model), x_(x), y_(y), s_(sigma), opt_(opt), n_(static_cast<int>(x.size())),
        m_(static_cast<int>(params.size())) {
    for (const auto& p : params) tr_.emplace_back(p);
  }

  int n() const { return n_; }
  int m() const { return m_; }
  const Transform& transform(int j) const { return tr_[j]; }

  std::vector<double> p_of(const std::vector<double>& q) const {
    std::vector<double> p(m_);
    for (int j = 0; j < m_; ++j) p[j] = tr_[j].p_of(q[j]);
    return p;
  }

  // Weighted residuals (y - f)/sigma and chi2; returns the index of the first non-finite residual or -1.
  int residuals(const std::vector<double>& p, std::vector<double>& rw, double& chi2) const {
    rw.resize(n_);
    chi2 = 0.0;
    for (int i = 0; i < n_; ++i) {
      rw[i] = (y_[i] - model_.f(x_[i], p)) / s_[i];
      if (!std::isfinite(rw[i])) {
        chi2 = kInf;
        return i;
      }
      chi2 += rw[i] * rw[i];
    }
    return -1;
  }

  // Weighted Jacobian in the parameters p: (df/dp_j)(x_i) / sigma_i, n x m row-major.
  void jacobian_p(const std::vector<double>& p, std::vector<double>& jw) const {
    jw.assign(static_cast<std::size_t>(n_) * m_, 0.0);
    if (model_.gradient) {
      std::vector<double> grad(m_);
      for (int i = 0; i < n_; ++i) {
        std::fill(grad.begin(), grad.end(), 0.0);
        model_.gradient(x_[i], p, grad);
        for (int j = 0; j < m_; ++j) jw[static_cast<std::size_t>(i) * m_ + j] = grad[j] / s_[i];
      }
      return;
    }
    std::vector<double> pp = p;
    for (int j = 0; j < m_; ++j) {
      const double h = opt_.fd_step * (p[j] != 0.0 ? std::fabs(p[j]) : 1.0);
      const bool up_ok = tr_[j].inside(p[j] + h), down_ok = tr_[j].inside(p[j] - h);
      const double hp = up_ok ? h : 0.0, hm = down_ok ? h : 0.0;
      for (int i = 0; i < n_; ++i) {
        pp[j] = p[j] + hp;
        const double fp = hp > 0.0 ? model_.f(x_[i], pp) : model_.f(x_[i], p);
        pp[j] = p[j] - hm;
        const double fm = hm > 0.0 ? model_.f(x_[i], pp) : model_.f(x_[i], p);
        const double span = hp + hm;
        jw[static_cast<std::size_t>(i) * m_ + j] = span > 0.0 ? (fp - fm) / span / s_[i] : 0.0;
      }
      pp[j] = p[j];
    }
  }

 private:
  const Model& model_;
  const std::vector<double>& x_;
  const std::vector<double>& y_;
  const std::vector<double>& s_;
  const Options& opt_;
  int n_, m_;
  std::vector<Transform> tr_;
};

void validate_inputs(const char* who, const Model& model, const std::vector<double>& x,
                     const std::vector<double>& y, const std::vector<double>& sigma_y,
                     const std::vector<Parameter>& parameters) {
  if (!model.f) throw std::invalid_argument(fmt::format("{}: the model has no function f", who));
  if (x.size() != y.size() || x.size() != sigma_y.size())
    throw std::invalid_argument(fmt::format("{}: x, y and sigma_y have different lengths ({}, {}, {})", who,
                                            x.size(), y.size(), sigma_y.size()));
  if (parameters.empty()) throw std::invalid_argument(fmt::format("{}: no parameters to fit", who));
  if (x.size() < parameters.size())
    throw std::invalid_argument(fmt::format("{}: {} data points for {} parameters: need at least {}", who,
                                            x.size(), parameters.size(), parameters.size()));
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (!std::isfinite(x[i])) throw std::invalid_argument(fmt::format("{}: x[{}] = {} is not finite", who, i, x[i]));
    if (!std::isfinite(y[i])) throw std::invalid_argument(fmt::format("{}: y[{}] = {} is not finite", who, i, y[i]));
    if (!(std::isfinite(sigma_y[i]) && sigma_y[i] > 0.0))
      throw std::invalid_argument(
          fmt::format("{}: sigma_y[{}] = {} is not a positive finite number", who, i, sigma_y[i]));
  }
  for (const auto& p : parameters) {
    if (std::isnan(p.lower) || std::isnan(p.upper) || !(p.lower < p.upper))
      throw std::invalid_argument(
          fmt::format("{}: parameter '{}': lower bound {} is not below upper bound {}", who, p.name, p.lower, p.upper));
    if (!std::isfinite(p.initial) || !(p.initial > p.lower && p.initial < p.upper))
      throw std::invalid_argument(fmt::format("{}: parameter '{}': initial value {} is not inside {}", who, p.name,
                                              p.initial, bounds_text(p)));
  }
}

}  // namespace

// ---- Goodness of fit ----------------------------------------------------------------------------------------

double regularized_gamma_q(double a, double x) {
  if (!(a > 0.0) || !(x >= 0.0) || std::isinf(a)) return kNaN;
  if (x == 0.0) return 1.0;
  if (std::isinf(x)) return 0.0;
  // log of the prefactor x^a e^-x / Gamma(a)
  const double log_pref = a * std::log(x) - x - std::lgamma(a);
  constexpr double eps = 1e-16;
  constexpr int max_terms = 100000;
  if (x < a + 1.0) {
    // P(a, x) = x^a e^-x / Gamma(a) * sum_{k>=0} x^k / (a (a+1) ... (a+k)); all terms positive, and the ratio
    // x/(a+k) of consecutive terms is < 1 here.
    double term = 1.0 / a, sum = term;
    for (int k = 1; k < max_terms; ++k) {
      term *= x / (a + k);
      sum += term;
      if (term < sum * eps) break;
    }
    return std::max(0.0, 1.0 - sum * std::exp(log_pref));
  }
  // Q(a, x) = x^a e^-x / Gamma(a) * 1/(x+1-a - 1(1-a)/(x+3-a - 2(2-a)/(x+5-a - ...))), evaluated from the
  // front by the modified Lentz method.
  constexpr double tiny = 1e-300;
  double b = x + 1.0 - a;
  double c = 1.0 / tiny, d = 1.0 / b, f = d;
  for (int k = 1; k < max_terms; ++k) {
    const double an = -k * (k - a);
    b += 2.0;
    d = an * d + b;
    if (std::fabs(d) < tiny) d = tiny;
    c = b + an / c;
    if (std::fabs(c) < tiny) c = tiny;
    d = 1.0 / d;
    const double delta = c * d;
    f *= delta;
    if (std::fabs(delta - 1.0) < eps) break;
  }
  return std::min(1.0, f * std::exp(log_pref));
}

double chi2_p_value(double chi2, int dof) {
  if (dof <= 0 || !(chi2 >= 0.0)) return kNaN;
  return regularized_gamma_q(0.5 * dof, 0.5 * chi2);
}

// ---- Parameters ---------------------------------------------------------------------------------------------

Parameter Parameter::free(std::string name, double initial) {
  Parameter p;
  p.name = std::move(name);
  p.initial = initial;
  return p;
}
Parameter Parameter::positive(std::string name, double initial) {
  Parameter p = free(std::move(name), initial);
  p.lower = 0.0;
  return p;
}
Parameter Parameter::bounded(std::string name, double initial, double lower, double upper) {
  Parameter p = free(std::move(name), initial);
  p.lower = lower;
  p.upper = upper;
  return p;
}

// ---- Levenberg–Marquardt --------------------------------------------------------------------------------------

FitResult levenberg_marquardt(const Model& model, const std::vector<double>& x, const std::vector<double>& y,
                              const std::vector<double>& sigma_y, const std::vector<Parameter>& parameters,
                              const Options& options) {
  constexpr const char* who = "levenberg_marquardt";
  validate_inputs(who, model, x, y, sigma_y, parameters);
  const Problem prob(model, x, y, sigma_y, parameters, options);
  const int n = prob.n(), m = prob.m();
  const auto mm = static_cast<std::size_t>(m);

  std::vector<double> q(m);
  for (int j = 0; j < m; ++j) q[j] = prob.transform(j).q_of(parameters[j].initial);
  std::vector<double> p = prob.p_of(q);

  std::vector<double> rw, rw_new, jw, a, g, mat, step(m), q_new(m), d(m);
  double chi2 = 0.0;
  if (const int bad = prob.residuals(p, rw, chi2); bad >= 0)
    throw std::invalid_argument(fmt::format("{}: the model is not finite at the initial parameters (point {}, x = {})",
                                            who, bad, x[bad]));

  FitResult res;
  res.n_points = n;
  for (const auto& par : parameters) res.names.push_back(par.name);

  double lambda = options.lambda0, nu = 2.0;
  constexpr double lambda_trusted = 1e6;  // above this the steps are too damped to signal convergence
  constexpr double lambda_max = 1e30;
  bool done = false;
  while (!done) {
    if (res.iterations >= options.max_iterations) {
      res.message = fmt::format("no convergence in {} iterations", options.max_iterations);
      break;
    }
    ++res.iterations;

    // Weighted Jacobian in the internal variables, normal matrix A = J^T W J and gradient g = J^T W r.
    prob.jacobian_p(p, jw);
    for (int j = 0; j < m; ++j) {
      const double t = prob.transform(j).dp_dq(q[j]);
      for (int i = 0; i < n; ++i) jw[static_cast<std::size_t>(i) * m + j] *= t;
    }
    gemm_tn(jw, jw, n, m, m, a);
    gemm_tn(jw, rw, n, m, 1, g);
    int dead = -1;
    for (int j = 0; j < m && dead < 0; ++j) {
      d[j] = a[j * mm + j];
      if (!(d[j] > 0.0) || !std::isfinite(d[j])) dead = j;
    }
    if (dead >= 0) {
      const std::string what = fmt::format(
          "parameter '{}' = {} has no effect on the model (zero or non-finite column of the Jacobian)",
          parameters[dead].name, p[dead]);
      if (res.iterations == 1) throw std::invalid_argument(fmt::format("{}: {} at the initial values", who, what));
      res.message = fmt::format("stopped at iteration {}: {}", res.iterations, what);
      break;
    }
    if (chi2 == 0.0) {
      res.converged = true;
      res.message = "exact fit (chi2 = 0)";
      break;
    }
    double cos_max = 0.0;
    for (int j = 0; j < m; ++j) cos_max = std::max(cos_max, std::fabs(g[j]) / std::sqrt(d[j] * chi2));
    if (cos_max <= options.gtol) {
      res.converged = true;
      res.message = fmt::format("gradient test: max |cos| = {:.3g} <= gtol", cos_max);
      break;
    }

    // Damped steps until chi2 decreases.
    for (;;) {
      // (A_s + lambda I) s = g_s with A_s = D^-1/2 A D^-1/2 (unit diagonal), step = D^-1/2 s.
      mat.resize(mm * mm);
      for (int i = 0; i < m; ++i)
        for (int j = 0; j < m; ++j)
          mat[i * mm + j] = a[i * mm + j] / std::sqrt(d[i] * d[j]) + (i == j ? lambda : 0.0);
      const double min_pivot = lu_factor(mat, m);
      bool have_step = min_pivot > 0.0;
      if (have_step) {
        for (int j = 0; j < m; ++j) step[j] = g[j] / std::sqrt(d[j]);
        lu_solve(mat, m, step);
        for (int j = 0; j < m; ++j) {
          step[j] /= std::sqrt(d[j]);
          have_step = have_step && std::isfinite(step[j]);
        }
      }
      bool small = have_step;
      double chi2_new = kInf;
      std::vector<double> p_new;
      if (have_step) {
        for (int j = 0; j < m; ++j) {
          q_new[j] = q[j] + step[j];
          small = small && std::fabs(step[j]) <= options.xtol * (std::fabs(q[j]) + 1.0 / std::sqrt(d[j]));
        }
        p_new = prob.p_of(q_new);
        prob.residuals(p_new, rw_new, chi2_new);
      }
      if (have_step && chi2_new < chi2) {
        double predicted = 0.0;  // decrease of the linearised chi2: s.g + lambda s.D s
        for (int j = 0; j < m; ++j) predicted += step[j] * (g[j] + lambda * d[j] * step[j]);
        const double decrease = chi2 - chi2_new;
        const double rho = predicted > 0.0 ? decrease / predicted : 0.0;
        const bool trusted = lambda <= lambda_trusted;
        const bool small_f = decrease <= options.ftol * chi2;
        q = q_new;
        p = std::move(p_new);
        rw.swap(rw_new);
        chi2 = chi2_new;
        lambda *= std::max(1.0 / 3.0, 1.0 - std::pow(2.0 * rho - 1.0, 3));
        nu = 2.0;
        if (trusted && (small || small_f)) {
          res.converged = true;
          res.message = small ? "step below xtol" : "relative decrease of chi2 below ftol";
          done = true;
        }
        break;
      }
      if (small && lambda <= lambda_trusted) {
        res.converged = true;
        res.message = "step below xtol (chi2 at its minimum to rounding)";
        done = true;
        break;
      }
      lambda *= nu;
      nu *= 2.0;
      if (!(lambda < lambda_max)) {
        res.message = fmt::format("chi2 could not be decreased further (damping {:.3g}, max |cos| = {:.3g})",
                                  lambda, cos_max);
        done = true;
        break;
      }
    }
  }

  // Covariance of p at the optimum: (J_p^T W J_p)^-1, inverted after scaling to unit diagonal.
  res.values = p;
  res.chi2 = chi2;
  res.dof = n - m;
  res.reduced_chi2 = res.dof > 0 ? chi2 / res.dof : kNaN;
  res.p_value = chi2_p_value(chi2, res.dof);
  res.covariance.assign(mm * mm, kNaN);
  prob.jacobian_p(p, jw);
  gemm_tn(jw, jw, n, m, m, a);
  bool regular = true;
  for (int j = 0; j < m; ++j) {
    d[j] = a[j * mm + j];
    regular = regular && d[j] > 0.0 && std::isfinite(d[j]);
  }
  if (regular) {
    for (int i = 0; i < m; ++i)
      for (int j = 0; j < m; ++j) a[i * mm + j] /= std::sqrt(d[i] * d[j]);
    const double min_pivot = lu_factor(a, m);
    regular = min_pivot > 1e-14;
    if (regular) {
      const std::vector<double> inv = lu_inverse(a, m);
      for (int i = 0; i < m; ++i)
        for (int j = 0; j < m; ++j)  // symmetrised against rounding
          res.covariance[i * mm + j] = 0.5 * (inv[i * mm + j] + inv[j * mm + i]) / std::sqrt(d[i] * d[j]);
    }
  }
  if (!regular) res.message += "; the normal matrix is singular at the final parameters: covariance undefined";
  const double scale = res.dof > 0 ? chi2 / res.dof : kNaN;
  res.covariance_scaled.resize(mm * mm);
  for (std::size_t k = 0; k < mm * mm; ++k) res.covariance_scaled[k] = res.covariance[k] * scale;
  res.stderr_.resize(m);
  res.stderr_unscaled.resize(m);
  for (int j = 0; j < m; ++j) {
    res.stderr_unscaled[j] = std::sqrt(res.covariance[j * mm + j]);
    res.stderr_[j] = std::sqrt(res.covariance_scaled[j * mm + j]);
  }
  return res;
}

// ---- Effective variance -------------------------------------------------------------------------------------

FitResult fit_effective_variance(const Model& model, const std::vector<double>& x,
                                 const std::vector<double>& sigma_x, const std::vector<double>& y,
                                 const std::vector<double>& sigma_y, const std::vector<Parameter>& parameters,
                                 const Options& options, int max_outer, double tol, int* outer_iterations) {
  constexpr const char* who = "fit_effective_variance";
  validate_inputs(who, model, x, y, sigma_y, parameters);
  if (sigma_x.size() != x.size())
    throw std::invalid_argument(
        fmt::format("{}: sigma_x has length {}, x has length {}", who, sigma_x.size(), x.size()));
  bool any_x_error = false;
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (!(std::isfinite(sigma_x[i]) && sigma_x[i] >= 0.0))
      throw std::invalid_argument(
          fmt::format("{}: sigma_x[{}] = {} is not a finite number >= 0", who, i, sigma_x[i]));
    any_x_error = any_x_error || sigma_x[i] > 0.0;
  }
  auto dfdx = [&](double xi, const std::vector<double>& p) {
    if (model.dfdx) return model.dfdx(xi, p);
    const double h = 1e-6 * (xi != 0.0 ? std::fabs(xi) : 1.0);
    return (model.f(xi + h, p) - model.f(xi - h, p)) / (2.0 * h);
  };

  std::vector<double> sigma_eff = sigma_y;
  FitResult res = levenberg_marquardt(model, x, y, sigma_eff, parameters, options);
  int outer = 1;
  bool settled = !any_x_error;
  std::vector<Parameter> start = parameters;
  while (!settled && outer < max_outer) {
    for (std::size_t i = 0; i < x.size(); ++i) {
      const double slope = sigma_x[i] > 0.0 ? dfdx(x[i], res.values) : 0.0;
      sigma_eff[i] = std::sqrt(sigma_y[i] * sigma_y[i] + slope * slope * sigma_x[i] * sigma_x[i]);
    }
    for (std::size_t j = 0; j < start.size(); ++j)
      if (start[j].lower < res.values[j] && res.values[j] < start[j].upper) start[j].initial = res.values[j];
    FitResult next = levenberg_marquardt(model, x, y, sigma_eff, start, options);
    ++outer;
    double change = 0.0;
    for (std::size_t j = 0; j < start.size(); ++j) {
      const double s = std::isfinite(next.stderr_unscaled[j]) ? next.stderr_unscaled[j] : 0.0;
      change = std::max(change, std::fabs(next.values[j] - res.values[j]) / (std::fabs(res.values[j]) + s));
    }
    res = std::move(next);
    settled = change <= tol;
  }
  if (!settled) {
    res.converged = false;
    res.message += fmt::format("; the effective variances did not settle in {} fits", max_outer);
  }
  if (outer_iterations) *outer_iterations = outer;
  return res;
}

// ---- The paper's fits ---------------------------------------------------------------------------------------

namespace {

struct Points {
  std::vector<double> x, sx, y, sy;
  int skipped = 0;
};

enum class Need { any, positive, nonzero };

bool meets(double v, Need need) {
  if (!std::isfinite(v)) return false;
  if (need == Need::positive) return v > 0.0;
  if (need == Need::nonzero) return v != 0.0;
  return true;
}

// Keeps the usable points (see fits.hpp). sx may be empty (then the result's sx is all 0).
Points usable_points(const char* who, const std::vector<double>& x, const std::vector<double>& sx,
                     const std::vector<double>& y, const std::vector<double>& sy, Need x_need, Need y_need,
                     int n_par) {
  if (x.size() != y.size() || x.size() != sy.size() || (!sx.empty() && sx.size() != x.size()))
    throw std::invalid_argument(fmt::format("{}: the input arrays have different lengths (x {}, x error {}, y {}, "
                                            "y error {})",
                                            who, x.size(), sx.size(), y.size(), sy.size()));
  Points pts;
  for (std::size_t i = 0; i < x.size(); ++i) {
    const double sxi = sx.empty() ? 0.0 : sx[i];
    const bool ok = meets(x[i], x_need) && meets(y[i], y_need) && std::isfinite(sy[i]) && sy[i] > 0.0 &&
                    std::isfinite(sxi) && sxi >= 0.0;
    if (!ok) {
      ++pts.skipped;
      continue;
    }
    pts.x.push_back(x[i]);
    pts.sx.push_back(sxi);
    pts.y.push_back(y[i]);
    pts.sy.push_back(sy[i]);
  }
  if (static_cast<int>(pts.x.size()) < n_par)
    throw std::invalid_argument(fmt::format("{}: {} usable points ({} skipped) for {} parameters", who,
                                            pts.x.size(), pts.skipped, n_par));
  return pts;
}

FitParameter param(const FitResult& r, int j) { return {r.values[j], r.stderr_[j], r.stderr_unscaled[j]}; }

// Log-space copy: X = log x (if log_x), Y = log |y|, sigma_Y = sigma_y/|y|, sigma_X = sigma_x/x.
void to_log(Points& pts, bool log_x) {
  for (std::size_t i = 0; i < pts.x.size(); ++i) {
    const double ay = std::fabs(pts.y[i]);
    pts.sy[i] /= ay;
    pts.y[i] = std::log(ay);
    if (log_x) {
      pts.sx[i] /= pts.x[i];
      pts.x[i] = std::log(pts.x[i]);
    }
  }
}

}  // namespace

Eq16Fit fit_eq16_pressure_density(const std::vector<double>& density_deviation,
                                  const std::vector<double>& density_deviation_err,
                                  const std::vector<double>& pressure, const std::vector<double>& pressure_err,
                                  const Eq16Options& options) {
  const int n_par = options.intercept ? 2 : 1;
  Points pts = usable_points("fit_eq16_pressure_density", density_deviation, density_deviation_err, pressure,
                             pressure_err, Need::any, Need::any, n_par);
  Model model;  // Eq. 16, parameters (k) or (k, intercept)
  model.f = [](double x, const std::vector<double>& p) {
    return laws::eq16_pressure(x, p[0], p.size() > 1 ? p[1] : 0.0);
  };
  model.gradient = [](double x, const std::vector<double>& p, std::vector<double>& g) {
    g[0] = x;
    if (p.size() > 1) g[1] = 1.0;
  };
  model.dfdx = [](double, const std::vector<double>& p) { return p[0]; };
  const std::vector<std::string>& names = laws::info(laws::Law::eq16).parameters;
  std::vector<Parameter> params{Parameter::free(names[0], 1.0)};
  if (options.intercept) params.push_back(Parameter::free("intercept", 0.0));

  Eq16Fit out;
  out.fit = fit_effective_variance(model, pts.x, pts.sx, pts.y, pts.sy, params, options.lm, 50, 1e-10,
                                   &out.outer_iterations);
  out.k = param(out.fit, 0);
  if (options.intercept) out.intercept = param(out.fit, 1);
  out.n_used = static_cast<int>(pts.x.size());
  out.n_skipped = pts.skipped;
  return out;
}

Eq17Fit fit_eq17_kinetic_stress(const std::vector<double>& re_over_i, const std::vector<double>& re_over_i_err,
                                const std::vector<double>& s_kin, const std::vector<double>& s_kin_err,
                                const Options& options) {
  Points pts = usable_points("fit_eq17_kinetic_stress", re_over_i, re_over_i_err, s_kin, s_kin_err, Need::positive,
                             Need::nonzero, 2);
  to_log(pts, true);
  // Start: unweighted straight line in log space.
  const double nx = static_cast<double>(pts.x.size());
  const double mx = std::accumulate(pts.x.begin(), pts.x.end(), 0.0) / nx;
  const double my = std::accumulate(pts.y.begin(), pts.y.end(), 0.0) / nx;
  double sxx = 0.0, sxy = 0.0;
  for (std::size_t i = 0; i < pts.x.size(); ++i) {
    sxx += (pts.x[i] - mx) * (pts.x[i] - mx);
    sxy += (pts.x[i] - mx) * (pts.y[i] - my);
  }
  const double b0 = sxx > 0.0 ? sxy / sxx : 0.0;
  const double a0 = std::exp(my - b0 * mx);

  Model model;  // Eq. 17 in logarithms, log|y| = log a + b log x, parameters (a, b)
  model.f = [](double lx, const std::vector<double>& p) { return laws::eq17_log_kinetic_stress(lx, p[0], p[1]); };
  model.gradient = [](double lx, const std::vector<double>& p, std::vector<double>& g) {
    laws::eq17_log_kinetic_stress_gradient(lx, p[0], g[0], g[1]);
  };
  model.dfdx = [](double, const std::vector<double>& p) { return laws::eq17_log_kinetic_stress_slope(p[1]); };
  const std::vector<std::string>& names = laws::info(laws::Law::eq17).parameters;
  const std::vector<Parameter> params{Parameter::positive(names[0], std::isfinite(a0) && a0 > 0.0 ? a0 : 1.0),
                                      Parameter::free(names[1], b0)};
  Eq17Fit out;
  out.fit = fit_effective_variance(model, pts.x, pts.sx, pts.y, pts.sy, params, options, 50, 1e-10,
                                   &out.outer_iterations);
  out.a = param(out.fit, 0);
  out.b = param(out.fit, 1);
  out.n_used = static_cast<int>(pts.x.size());
  out.n_skipped = pts.skipped;
  return out;
}

Eq18Fit fit_eq18_potential_stress(const std::vector<double>& J, const std::vector<double>& J_err,
                                  const std::vector<double>& ratio, const std::vector<double>& ratio_err,
                                  const Options& options) {
  Points pts =
      usable_points("fit_eq18_potential_stress", J, J_err, ratio, ratio_err, Need::positive, Need::any, 2);
  // Start: for I0 on a log grid, mu_s is a weighted linear fit of y - s = mu_s (1 - s), s = J/(I0 + J); keep
  // the pair with the smallest chi2.
  const double xmin = *std::min_element(pts.x.begin(), pts.x.end());
  const double xmax = *std::max_element(pts.x.begin(), pts.x.end());
  double best_chi2 = kInf, best_mu = 0.0, best_i0 = std::sqrt(xmin * xmax);
  constexpr int grid = 81;
  for (int k = 0; k < grid; ++k) {
    const double i0 = std::exp(std::log(xmin * 1e-2) + (std::log(xmax * 1e2) - std::log(xmin * 1e-2)) * k / (grid - 1));
    double num = 0.0, den = 0.0;
    for (std::size_t i = 0; i < pts.x.size(); ++i) {
      const double s = pts.x[i] / (i0 + pts.x[i]), w = 1.0 / (pts.sy[i] * pts.sy[i]);
      num += w * (pts.y[i] - s) * (1.0 - s);
      den += w * (1.0 - s) * (1.0 - s);
    }
    const double mu = den > 0.0 ? num / den : 0.0;
    double c2 = 0.0;
    for (std::size_t i = 0; i < pts.x.size(); ++i) {
      const double s = pts.x[i] / (i0 + pts.x[i]), r = (pts.y[i] - mu - (1.0 - mu) * s) / pts.sy[i];
      c2 += r * r;
    }
    if (c2 < best_chi2) {
      best_chi2 = c2;
      best_mu = mu;
      best_i0 = i0;
    }
  }

  Model model;  // Eq. 18 as y = mu_s + (1 - mu_s) J/(I0 + J), the same as mu_s + (1 - mu_s)/(I0/J + 1)
  model.f = [](double j, const std::vector<double>& p) { return laws::eq18_potential_ratio_fitted(j, p[0], p[1]); };
  model.gradient = [](double j, const std::vector<double>& p, std::vector<double>& g) {
    laws::eq18_potential_ratio_gradient(j, p[0], p[1], g[0], g[1]);
  };
  model.dfdx = [](double j, const std::vector<double>& p) { return laws::eq18_potential_ratio_slope(j, p[0], p[1]); };
  const std::vector<std::string>& names = laws::info(laws::Law::eq18).parameters;
  const std::vector<Parameter> params{Parameter::free(names[0], best_mu), Parameter::positive(names[1], best_i0)};
  Eq18Fit out;
  out.fit = fit_effective_variance(model, pts.x, pts.sx, pts.y, pts.sy, params, options, 50, 1e-10,
                                   &out.outer_iterations);
  out.mu_s = param(out.fit, 0);
  out.I0 = param(out.fit, 1);
  out.n_used = static_cast<int>(pts.x.size());
  out.n_skipped = pts.skipped;
  return out;
}

Eq19Fit fit_eq19_pressure(const std::vector<double>& x, const std::vector<double>& pressure,
                          const std::vector<double>& pressure_err, const Options& options) {
  Points pts = usable_points("fit_eq19_pressure", x, {}, pressure, pressure_err, Need::positive, Need::positive, 3);
  to_log(pts, true);
  const std::size_t n = pts.x.size();

  // Start: beta_inert from the smallest x (where the x^2 branch dominates), and for m on a grid beta_int from
  // the largest x; keep the m with the smallest chi2.
  std::vector<std::size_t> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](std::size_t i, std::size_t j) { return pts.x[i] < pts.x[j]; });
  const std::size_t k = std::max<std::size_t>(1, n / 5);
  double lbi0 = 0.0;
  for (std::size_t i = 0; i < k; ++i) lbi0 += pts.y[order[i]] - 2.0 * pts.x[order[i]];
  lbi0 /= static_cast<double>(k);
  double best_chi2 = kInf, best_m = 2.0 / 3.0, best_lbt = 0.0;
  for (int step = 1; step < 40; ++step) {
    const double m = 0.05 * step;
    double lbt = 0.0;
    for (std::size_t i = n - k; i < n; ++i) lbt += pts.y[order[i]] - m * pts.x[order[i]];
    lbt /= static_cast<double>(k);
    double c2 = 0.0, wu, wv;
    for (std::size_t i = 0; i < n; ++i) {
      const double r = (pts.y[i] - laws::eq19_log_pressure(pts.x[i], lbi0, lbt, m, wu, wv)) / pts.sy[i];
      c2 += r * r;
    }
    if (c2 < best_chi2) {
      best_chi2 = c2;
      best_m = m;
      best_lbt = lbt;
    }
  }

  Model model;  // Eq. 19 in logarithms, log y over log x, parameters (beta_inert, beta_int, m_int)
  model.f = [](double lx, const std::vector<double>& p) {
    double wu, wv;
    return laws::eq19_log_pressure(lx, std::log(p[0]), std::log(p[1]), p[2], wu, wv);
  };
  model.gradient = [](double lx, const std::vector<double>& p, std::vector<double>& g) {
    laws::eq19_log_pressure_gradient(lx, p[0], p[1], p[2], g[0], g[1], g[2]);
  };
  const std::vector<std::string>& names = laws::info(laws::Law::eq19).parameters;
  const std::vector<Parameter> params{Parameter::positive(names[0], std::exp(lbi0)),
                                      Parameter::positive(names[1], std::exp(best_lbt)),
                                      Parameter::free(names[2], best_m)};
  Eq19Fit out;
  out.fit = levenberg_marquardt(model, pts.x, pts.y, pts.sy, params, options);
  out.beta_inert = param(out.fit, 0);
  out.beta_int = param(out.fit, 1);
  out.m_int = param(out.fit, 2);

  // Crossover x_c = (beta_int/beta_inert)^(1/(2 - m)); linear propagation of the covariance.
  const double bi = out.fit.values[0], bt = out.fit.values[1], m = out.fit.values[2];
  const double lratio = std::log(bt / bi);
  const double xc = laws::eq19_crossover(bi, bt, m);
  const double grad[3] = {-xc / (bi * (2.0 - m)), xc / (bt * (2.0 - m)), xc * lratio / ((2.0 - m) * (2.0 - m))};
  double var = 0.0, var_scaled = 0.0;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      var += grad[i] * out.fit.cov(i, j) * grad[j];
      var_scaled += grad[i] * out.fit.cov_scaled(i, j) * grad[j];
    }
  out.x_c = {m != 2.0 ? xc : kNaN, std::sqrt(var_scaled), std::sqrt(var)};
  out.n_used = static_cast<int>(n);
  out.n_skipped = pts.skipped;
  return out;
}

// ---- S_diss threshold ---------------------------------------------------------------------------------------

DissipativeThreshold dissipative_threshold(const std::vector<double>& pressure, const std::vector<double>& s_diss,
                                           const std::vector<double>& s_diss_err, const ThresholdOptions& options) {
  if (pressure.size() != s_diss.size() || pressure.size() != s_diss_err.size())
    throw std::invalid_argument(fmt::format(
        "dissipative_threshold: pressure, s_diss and s_diss_err have different lengths ({}, {}, {})",
        pressure.size(), s_diss.size(), s_diss_err.size()));
  if (!(std::isfinite(options.tolerance) && options.tolerance >= 0.0) ||
      !(std::isfinite(options.n_sigma) && options.n_sigma >= 0.0))
    throw std::invalid_argument(fmt::format("dissipative_threshold: tolerance {} and n_sigma {} must be finite and >= 0",
                                            options.tolerance, options.n_sigma));
  DissipativeThreshold out;
  std::vector<int> used;
  for (std::size_t i = 0; i < pressure.size(); ++i) {
    const bool ok = std::isfinite(pressure[i]) && pressure[i] > 0.0 && std::isfinite(s_diss[i]) &&
                    std::isfinite(s_diss_err[i]) && s_diss_err[i] >= 0.0;
    if (ok)
      used.push_back(static_cast<int>(i));
    else
      ++out.n_skipped;
  }
  out.n_used = static_cast<int>(used.size());
  if (used.empty()) return out;
  std::stable_sort(used.begin(), used.end(), [&](int i, int j) { return pressure[i] < pressure[j]; });
  auto deviates = [&](int i) {
    return std::fabs(s_diss[i] - 1.0) > options.tolerance + options.n_sigma * s_diss_err[i];
  };
  std::size_t first = used.size();
  for (std::size_t k = 0; k < used.size(); ++k)
    if (deviates(used[k])) {
      first = k;
      break;
    }
  if (first == used.size()) {
    out.status = ThresholdStatus::all_within;
    out.lower = pressure[used.back()];
    out.upper = kInf;
    return out;
  }
  out.first_deviating = used[first];
  out.upper = pressure[used[first]];
  for (std::size_t k = first + 1; k < used.size(); ++k)
    if (!deviates(used[k])) ++out.n_within_above;
  if (first == 0) {
    out.status = ThresholdStatus::none_within;
    out.lower = 0.0;
    return out;
  }
  out.status = ThresholdStatus::bracketed;
  out.lower = pressure[used[first - 1]];
  out.threshold = std::sqrt(out.lower * out.upper);
  return out;
}

}  // namespace sph::fit
