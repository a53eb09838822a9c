// The scaling laws of the implicit viscosities, the paper's Eqs. 16–19 (docs/analysis.md, docs/physics.md):
// each declared once, here, with its name, its formula and its parameters, and evaluated by the functions
// below. The fits (study/fits.hpp) fit them, the analysis (study/analysis.hpp) reports them, the laws files
// (laws/scaling_laws.hpp) store them and the prediction (study/predict.hpp) evaluates them.
//
// A law that is fitted in another form (Eqs. 17 and 19 in logarithms, Eq. 18 without the division by J)
// has that form here too, with the derivatives the fit uses: the fit and the prediction each evaluate the
// form they always did, to the same bits. Plain host code: no Kokkos, no file format.
#pragma once

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

namespace sph::laws {

enum class Law { eq16, eq17, eq18, eq19 };

// A quantity computed from a law's fitted parameters and stored beside them.
struct DerivedParameter {
  std::string name;     // "x_c"
  std::string meaning;  // "crossover"
};

struct LawInfo {
  Law law;
  std::string key;      // "eq16": the table of a laws file, the group of an analysis file, the key in --json
  std::string label;    // "Eq. 16": reports and messages
  std::string formula;  // "P_tot/Sigma_stiff = k (rho/rho0 - 1)"
  std::string where;    // what its variable is, when it is not a result of a run ("x = Ma/Re^(1/2)"), or ""
  std::string paper;    // what the paper finds for the parameters ("k = 1")
  std::vector<std::string> parameters;     // fitted, in the order of the fit and of its covariance matrix
  std::vector<DerivedParameter> derived;   // computed from the fitted ones, stored after them
};

// The four laws, in the order eq16, eq17, eq18, eq19.
const std::vector<LawInfo>& all();
const LawInfo& info(Law law);
// By key ("eq16" .. "eq19"); throws std::invalid_argument for another name.
const LawInfo& info(const std::string& key);

// The law as one line: the formula, then `where` after a comma ("S_pot/P_tot = ..., J = P_tot/Sigma_stiff").
std::string statement(const LawInfo& law);
// The names of its parameters as files store them: the fitted ones, then the derived ones.
std::vector<std::string> parameter_names(const LawInfo& law);

// ---- Eq. 16: P_tot/Sigma_stiff = k (rho/rho0 - 1) ---------------------------------------------------------
// With an offset c when the fit has one (Eq16Options::intercept); the law itself has none.
inline double eq16_pressure(double density_deviation, double k, double c = 0.0) {
  return k * density_deviation + c;
}
// The density deviation rho/rho0 - 1 that a total pressure P_tot/Sigma_stiff implies.
inline double eq16_density_deviation(double pressure, double k) { return pressure / k; }

// ---- Eq. 17: |S_kin|/Sigma_shear = a (Re/I)^b ---------------------------------------------------------------
inline double eq17_kinetic_stress(double re_over_i, double a, double b) { return a * std::pow(re_over_i, b); }
// The form it is fitted in: log(|S_kin|/Sigma_shear) = log a + b log(Re/I), a function of log(Re/I);
// derivatives with respect to a and b, and to log(Re/I).
inline double eq17_log_kinetic_stress(double log_re_over_i, double a, double b) {
  return std::log(a) + b * log_re_over_i;
}
inline void eq17_log_kinetic_stress_gradient(double log_re_over_i, double a, double& d_a, double& d_b) {
  d_a = 1.0 / a;
  d_b = log_re_over_i;
}
inline double eq17_log_kinetic_stress_slope(double b) { return b; }

// ---- Eq. 18: S_pot/P_tot = mu_s + (1 - mu_s)/(I0/J + 1), J = P_tot/Sigma_stiff -----------------------------
inline double eq18_potential_ratio(double J, double mu_s, double I0) { return mu_s + (1.0 - mu_s) / (I0 / J + 1.0); }
// The form it is fitted in, mu_s + (1 - mu_s) J/(I0 + J) (the same law); derivatives with respect to mu_s and
// I0, and to J.
inline double eq18_potential_ratio_fitted(double J, double mu_s, double I0) {
  return mu_s + (1.0 - mu_s) * J / (I0 + J);
}
inline void eq18_potential_ratio_gradient(double J, double mu_s, double I0, double& d_mu_s, double& d_I0) {
  const double den = I0 + J;
  d_mu_s = 1.0 - J / den;
  d_I0 = -(1.0 - mu_s) * J / (den * den);
}
inline double eq18_potential_ratio_slope(double J, double mu_s, double I0) {
  const double den = I0 + J;
  return (1.0 - mu_s) * I0 / (den * den);
}

// ---- Eq. 19: P_tot/Sigma_stiff = ((beta_inert x^2)^-1 + (beta_int x^m_int)^-1)^-1, x = Ma/Re^(1/2) -----------
inline double eq19_pressure(double x, double beta_inert, double beta_int, double m_int) {
  return 1.0 / (1.0 / (beta_inert * x * x) + 1.0 / (beta_int * std::pow(x, m_int)));
}
// The form it is fitted in: log P = -log(exp(u) + exp(v)), u = -(log beta_inert + 2 log x),
// v = -(log beta_int + m_int log x), a function of log x and of the logarithms of the betas, evaluated without
// overflow. share_inert and share_int receive the shares exp(u)/(exp(u) + exp(v)) and exp(v)/(...) of the
// x^2 (inertial) and the x^m_int branch in 1/P, from which the derivatives follow.
inline double eq19_log_pressure(double log_x, double log_beta_inert, double log_beta_int, double m_int,
                                double& share_inert, double& share_int) {
  const double u = -(log_beta_inert + 2.0 * log_x), v = -(log_beta_int + m_int * log_x);
  const double hi = std::max(u, v);
  const double lse = hi + std::log1p(std::exp(-std::fabs(u - v)));
  share_inert = std::exp(u - lse);
  share_int = std::exp(v - lse);
  return -lse;
}
// Its derivatives with respect to beta_inert, beta_int and m_int.
inline void eq19_log_pressure_gradient(double log_x, double beta_inert, double beta_int, double m_int,
                                       double& d_beta_inert, double& d_beta_int, double& d_m_int) {
  double share_inert, share_int;
  eq19_log_pressure(log_x, std::log(beta_inert), std::log(beta_int), m_int, share_inert, share_int);
  d_beta_inert = share_inert / beta_inert;
  d_beta_int = share_int / beta_int;
  d_m_int = share_int * log_x;
}
// The crossover x_c, where the two branches are equal (beta_inert x^2 = beta_int x^m_int):
// (beta_int/beta_inert)^(1/(2 - m_int)).
inline double eq19_crossover(double beta_inert, double beta_int, double m_int) {
  return std::exp(std::log(beta_int / beta_inert) / (2.0 - m_int));
}

}  // namespace sph::laws
