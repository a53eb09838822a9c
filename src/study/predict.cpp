#include "study/predict.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include <fmt/format.h>

#include "io/number_format.hpp"
#include "laws/laws.hpp"

namespace sph {

namespace {

const double kNaN = std::numeric_limits<double>::quiet_NaN();

using laws::Law;

// "Eq. 19"
const char* label(Law law) { return laws::info(law).label.c_str(); }

// The names as one string: "Eq. 16, Eq. 19".
std::string joined(const std::vector<std::string>& names) {
  std::string s;
  for (const std::string& n : names) s += (s.empty() ? "" : ", ") + n;
  return s;
}

// The quantities predicted from the laws at fixed Re and Ma, and the laws each one uses (bit 16 .. 19 - 16).
enum Quantity { kPNorm, kDensity, kI, kPotRatio, kEtaPot, kEtaKin, kQuantities };
using LawValues = std::array<double, kQuantities>;
constexpr unsigned bit(laws::Law law) { return 1u << static_cast<unsigned>(law); }
constexpr unsigned kEq16 = bit(laws::Law::eq16), kEq17 = bit(laws::Law::eq17), kEq18 = bit(laws::Law::eq18),
                   kEq19 = bit(laws::Law::eq19);
constexpr unsigned kUses[kQuantities] = {kEq19, kEq19 | kEq16, kEq19, kEq19 | kEq18, kEq19 | kEq18, kEq19 | kEq17};

LawValues evaluate_laws(const ScalingLaws& L, double Re, double Ma) {
  LawValues v;
  v.fill(kNaN);
  const double x = Ma / std::sqrt(Re);
  if (L.has_eq19) {
    v[kPNorm] = laws::eq19_pressure(x, L.beta_inert, L.beta_int, L.m_int);
    v[kI] = Ma / std::sqrt(v[kPNorm]);
  }
  if (L.has_eq16) v[kDensity] = laws::eq16_density_deviation(v[kPNorm], L.k);
  if (L.has_eq18) v[kPotRatio] = laws::eq18_potential_ratio(v[kPNorm], L.mu_s, L.I0);
  // S_pot/Sigma_shear = (S_pot/P_tot) (P_tot/Sigma_stiff) (Sigma_stiff/Sigma_shear), Sigma_stiff/Sigma_shear = Re/Ma^2.
  v[kEtaPot] = v[kPotRatio] * v[kPNorm] * Re / (Ma * Ma);
  if (L.has_eq17) v[kEtaKin] = laws::eq17_kinetic_stress(Re / v[kI], L.a, L.b);
  return v;
}

// First-order propagation: for each present law, the Jacobian of every quantity with respect to its parameters
// by central differences (step 1e-6 max(|p|, stderr)), and sigma_q^2 = sum over the laws q uses of J C J^T with
// C the law's scaled covariance (its diagonal from the stderr values when the file has none: `diagonal_only`).
// The laws are fitted to different data (or the same points in different variables) separately, so their
// cross-covariances are taken as zero.
LawValues propagate(const ScalingLaws& L, double Re, double Ma, const LawValues& value,
                    std::vector<std::string>& diagonal_only) {
  LawValues var{};
  ScalingLaws M = L;  // perturbed one parameter at a time, then restored
  for (const ScalingLawFields& law : scaling_law_fields()) {
    if (!(L.*law.present)) continue;
    const std::size_t n = laws::info(law.law).parameters.size();  // the fitted ones (not x_c)
    std::vector<double> C = (L.*law.fit).covariance;
    if (C.size() != n * n) {
      C.assign(n * n, 0.0);
      for (std::size_t j = 0; j < n; ++j) C[j * n + j] = (L.*law.stderr_[j]) * (L.*law.stderr_[j]);
      if (L.has_eq19) diagonal_only.push_back(laws::info(law.law).label);
    }
    std::vector<LawValues> J(n);  // J[j][q] = d quantity_q / d p_j
    for (std::size_t j = 0; j < n; ++j) {
      const double p0 = L.*law.value[j];
      const double scale = std::fmax(std::fabs(p0), L.*law.stderr_[j]);  // fmax ignores a NaN stderr
      const double h = 1e-6 * (scale > 0 && std::isfinite(scale) ? scale : 1.0);
      M.*law.value[j] = p0 + h;
      const LawValues up = evaluate_laws(M, Re, Ma);
      M.*law.value[j] = p0 - h;
      const LawValues down = evaluate_laws(M, Re, Ma);
      M.*law.value[j] = p0;
      const double step = (p0 + h) - (p0 - h);  // the step as represented
      for (int q = 0; q < kQuantities; ++q) J[j][q] = (up[q] - down[q]) / step;
    }
    for (int q = 0; q < kQuantities; ++q) {
      if (!(kUses[q] & bit(law.law)) || !std::isfinite(value[q])) continue;
      for (std::size_t i = 0; i < n; ++i)
        for (std::size_t j = 0; j < n; ++j) var[q] += J[i][q] * C[i * n + j] * J[j][q];
    }
  }
  LawValues err;
  for (int q = 0; q < kQuantities; ++q) err[q] = std::isfinite(value[q]) ? std::sqrt(var[q]) : kNaN;
  return err;
}

}  // namespace

Prediction predict(const ScalingLaws& L, const PredictInput& in) {
  const double nan = kNaN;
  for (const auto& [name, v] : {std::pair<const char*, double>{"s", in.spacing}, {"shear rate", in.shear_rate},
                                 {"eta0", in.eta0}, {"B", in.B}, {"rho0", in.rho0}, {"the EOS exponent", in.eos_exponent}})
    if (!(v > 0) || !std::isfinite(v))
      throw std::invalid_argument(fmt::format("{} = {} is not a finite number > 0", name, v));
  Prediction p{};
  const double cs = std::sqrt(in.eos_exponent * in.B / in.rho0);
  p.Re = in.rho0 * in.shear_rate * in.spacing * in.spacing / in.eta0;
  p.Ma = in.shear_rate * in.spacing / cs;
  p.x19 = p.Ma / std::sqrt(p.Re);
  // A case that no SPH fluid of this kind can be: refused rather than answered with infinities.
  if (!std::isfinite(p.Re) || !std::isfinite(p.Ma) || !(p.Re > 0) || !(p.Ma > 0) || !std::isfinite(p.x19))
    throw std::invalid_argument(fmt::format("Re = {:.3g} and Ma = {:.3g} of these inputs are not finite numbers > 0",
                                            p.Re, p.Ma));
  if (p.Ma >= 1.0)
    throw std::invalid_argument(fmt::format(
        "Ma = shear rate * s / c_s = {:.3g} >= 1 (c_s = {:.3g} m/s): the shear is supersonic at the particle scale, "
        "where weakly compressible SPH, and the laws fitted to it, need Ma << 1 (the paper's cases have Ma <= 0.6); "
        "raise B or lower the shear rate or s",
        p.Ma, cs));
  const double x = p.x19;
  const LawValues v = evaluate_laws(L, p.Re, p.Ma);
  const LawValues e = propagate(L, p.Re, p.Ma, v, p.diagonal_only);
  p.P_norm = v[kPNorm];
  p.P_norm_stderr = e[kPNorm];
  p.P_tot = p.P_norm * in.eos_exponent * in.B;
  p.P_tot_stderr = p.P_norm_stderr * in.eos_exponent * in.B;
  p.I = v[kI];
  p.I_stderr = e[kI];
  p.density_error = v[kDensity];
  p.density_error_stderr = e[kDensity];
  p.pot_ratio = v[kPotRatio];
  p.pot_ratio_stderr = e[kPotRatio];
  p.eta_pot_over_eta0 = v[kEtaPot];
  p.eta_pot_stderr = e[kEtaPot];
  p.eta_kin_over_eta0 = v[kEtaKin];
  p.eta_kin_stderr = e[kEtaKin];
  p.below_threshold = std::isfinite(L.threshold) && p.P_norm < L.threshold;
  p.diss_deviation = nan;
  if (L.p_points.size() >= 2 && p.P_norm >= L.p_points.front() && p.P_norm <= L.p_points.back()) {
    const auto it = std::upper_bound(L.p_points.begin(), L.p_points.end(), p.P_norm);
    const std::size_t hi = std::min<std::size_t>(static_cast<std::size_t>(it - L.p_points.begin()), L.p_points.size() - 1);
    const std::size_t lo = hi - 1;
    const double t = std::log(p.P_norm / L.p_points[lo]) / std::log(L.p_points[hi] / L.p_points[lo]);
    const double d0 = L.diss_points[lo], d1 = L.diss_points[hi];
    if (d0 * d1 > 0)  // same sign: a power law between the two points (log-log), as the figures show them
      p.diss_deviation = (d0 > 0 ? 1.0 : -1.0) * std::exp(std::log(std::fabs(d0)) + t * std::log(d1 / d0));
    else
      p.diss_deviation = d0 + t * (d1 - d0);
  }
  // What cannot be predicted, grouped by the absent law it needs.
  auto absent = [&](const char* law, const LawFitInfo& info, const char* quantities) {
    p.unavailable.push_back(fmt::format("no fit of {}{}: cannot predict {}", law,
                                        info.note.empty() ? "" : " (" + info.note + ")", quantities));
  };
  if (!L.has_eq19)
    absent(label(Law::eq19), L.eq19_fit,
           "the total pressure, and with it the density error, the inertial number, the potential and kinetic "
           "viscosities and the dissipative-viscosity deviation");
  if (!L.has_eq16) absent(label(Law::eq16), L.eq16_fit, "the density error");
  if (!L.has_eq17) absent(label(Law::eq17), L.eq17_fit, "the kinetic viscosity");
  if (!L.has_eq18) absent(label(Law::eq18), L.eq18_fit, "the potential viscosity");
  // Laws that are used but weakly determined.
  auto weak = [&](const char* law, bool present, const LawFitInfo& f) {
    if (!present) return;
    if (f.dof <= 0)
      p.warnings.push_back(fmt::format("{} has as many parameters as points ({}; dof = {}): it interpolates them and "
                                       "its uncertainty is unknown",
                                       law, f.n_points, f.dof));
    else if (f.p_value < 1e-3)
      p.warnings.push_back(fmt::format("{} describes its points poorly (chi2/dof = {:.3g}/{}, p = {:.2g})", law, f.chi2,
                                       f.dof, f.p_value));
  };
  weak(label(Law::eq19), L.has_eq19, L.eq19_fit);
  weak(label(Law::eq16), L.has_eq16 && L.has_eq19, L.eq16_fit);
  weak(label(Law::eq17), L.has_eq17 && L.has_eq19, L.eq17_fit);
  weak(label(Law::eq18), L.has_eq18 && L.has_eq19, L.eq18_fit);
  if (x < L.x19_min || x > L.x19_max)
    p.warnings.push_back(fmt::format("Ma/Re^(1/2) = {:.3g} lies outside the fitted range {:.3g} .. {:.3g}: the laws "
                                     "are extrapolated",
                                     x, L.x19_min, L.x19_max));
  if (std::isfinite(p.P_norm) && std::isnan(p.diss_deviation))
    p.warnings.push_back(fmt::format("P_tot/Sigma_stiff = {:.3g} lies outside the measured points{}: no "
                                     "dissipative-viscosity deviation",
                                     p.P_norm,
                                     L.p_points.size() >= 2
                                         ? fmt::format(" ({:.3g} .. {:.3g})", L.p_points.front(), L.p_points.back())
                                         : std::string(" (fewer than 2 with P_tot > 0)")));
  // A law that is present but gives no finite value here describes nothing at this point.
  for (const auto& [name, v] : {std::pair<const char*, double>{"P_tot/Sigma_stiff", L.has_eq19 ? p.P_norm : 0.0},
                                 {"rho/rho0 - 1", L.has_eq16 && L.has_eq19 ? p.density_error : 0.0},
                                 {"eta_kin/eta0", L.has_eq17 && L.has_eq19 ? p.eta_kin_over_eta0 : 0.0},
                                 {"S_pot/P_tot", L.has_eq18 && L.has_eq19 ? p.pot_ratio : 0.0}})
    if (!std::isfinite(v) && (p.P_norm > 0 || std::string(name) == "P_tot/Sigma_stiff" || std::string(name) == "rho/rho0 - 1"))
      throw std::invalid_argument(fmt::format("the laws give {} = {} at Re = {:.3g}, Ma = {:.3g}: outside what they "
                                              "can describe",
                                              name, v, p.Re, p.Ma));
  if (!p.diagonal_only.empty())
    p.warnings.push_back(fmt::format("correlations unknown: diagonal errors only (no covariance stored for {}, as in "
                                     "files written before `sphshear analyze` stored it; the propagated errors "
                                     "neglect the correlations of the parameters)",
                                     joined(p.diagonal_only)));
  return p;
}

namespace {

std::string value(double v) { return std::isfinite(v) ? fmt::format("{:.4g}", v) : std::string("not predicted"); }
// A predicted value with its propagated standard error ("error unknown" when a law it uses has none, e.g. dof = 0).
std::string value_pm(double v, double e) {
  if (!std::isfinite(v)) return value(v);
  return std::isfinite(e) ? with_error(v, e) : fmt::format("{:.4g} (error unknown)", v);
}
std::string pm(double v, double e) { return with_error(v, e); }
std::string quality(const char* law, const LawFitInfo& f) {
  return fmt::format("    {}: {} points, chi2/dof = {:.3g}/{}, p = {:.3g}\n", law, f.n_points, f.chi2, f.dof, f.p_value);
}
// A law's fitted parameters, "Eq. 18: mu_s = 0.05 ± 0.01, I0 = ...", or "Eq. 18 absent".
std::string fitted(const ScalingLaws& L, Law law) {
  const ScalingLawFields& f = scaling_law_fields()[static_cast<std::size_t>(law)];
  const laws::LawInfo& about = laws::info(law);
  if (!(L.*f.present)) return about.label + " absent";
  std::string s = about.label + ":";
  for (std::size_t j = 0; j < about.parameters.size(); ++j)
    s += fmt::format("{} {} = {}", j ? "," : "", about.parameters[j], pm(L.*f.value[j], L.*f.stderr_[j]));
  return s;
}

}  // namespace

std::string format_prediction(const Prediction& p, const PredictInput& in, const ScalingLaws& L) {
  std::ostringstream out;
  out << fmt::format("sphshear prediction for s = {:g} m, shear rate = {:g} 1/s, eta0 = {:g} Pa s, B = {:g} Pa\n",
                     in.spacing, in.shear_rate, in.eta0, in.B);
  if (L.origin == reference_laws_origin)
    out << fmt::format("  reference laws: {}\n  (the {}; --fits FILE uses other laws)\n", L.source, L.origin);
  else
    out << fmt::format("  fits: {}\n  source: {}\n", L.origin, L.source);
  out << fmt::format("  Re = {:.4g}, Ma = {:.4g}, Ma/Re^(1/2) = {:.4g}\n", p.Re, p.Ma, p.x19);
  out << fmt::format("  total pressure          P_tot/Sigma_stiff = {}  ({}{})\n", value_pm(p.P_norm, p.P_norm_stderr),
                     std::isfinite(p.P_tot) ? fmt::format("P_tot = {} Pa; ", value_pm(p.P_tot, p.P_tot_stderr))
                                            : std::string(),
                     fitted(L, Law::eq19));
  out << fmt::format("  density error           rho/rho0 - 1      = {}  ({})\n",
                     value_pm(p.density_error, p.density_error_stderr),
                     fitted(L, Law::eq16));
  out << fmt::format("  inertial number         I                 = {}\n", value_pm(p.I, p.I_stderr));
  out << fmt::format("  potential viscosity     eta_pot/eta0      = {}  (S_pot/P_tot = {}; {})\n",
                     value_pm(p.eta_pot_over_eta0, p.eta_pot_stderr), value_pm(p.pot_ratio, p.pot_ratio_stderr),
                     fitted(L, Law::eq18));
  out << fmt::format("  kinetic viscosity       |eta_kin|/eta0    = {}  ({})\n",
                     value_pm(p.eta_kin_over_eta0, p.eta_kin_stderr),
                     fitted(L, Law::eq17));
  std::string threshold;
  if (std::isfinite(L.threshold) && std::isfinite(p.P_norm))
    threshold = fmt::format("{} the 0.5 % threshold P_tot/Sigma_stiff = {:.3g} (bracket {:.3g} .. {:.3g})",
                            p.below_threshold ? "below" : "above", L.threshold, L.threshold_lower, L.threshold_upper);
  else if (std::isfinite(L.threshold))
    threshold = fmt::format("0.5 % threshold P_tot/Sigma_stiff = {:.3g}", L.threshold);
  else
    threshold = fmt::format("threshold not bracketed: {}, {:.3g} .. {:.3g}", L.threshold_status, L.threshold_lower,
                            L.threshold_upper);
  out << fmt::format("  dissipative viscosity   eta_diss/eta0 - 1 = {}  ({}interpolated between {} measured points; {})\n",
                     value(p.diss_deviation), std::isfinite(p.diss_deviation) ? "no error estimate: " : "",
                     L.p_points.size(), threshold);
  out << "  errors (±): first-order propagation of the covariances of the laws' parameters\n";
  out << "  fits used (standard errors scaled by sqrt(chi2/dof), docs/analysis.md):\n";
  for (const ScalingLawFields& f : scaling_law_fields())
    if (L.*f.present) out << quality(label(f.law), L.*f.fit);
  for (const std::string& u : p.unavailable) out << "  not predicted: " << u << "\n";
  for (const std::string& w : p.warnings) out << "  warning: " << w << "\n";
  return out.str();
}

Json prediction_json(const Prediction& p, const PredictInput& in, const ScalingLaws& laws) {
  Json j = Json::object();
  j.set("schema", "sphshear-prediction/1");
  j.set("input", Json::object()
                     .set("spacing", with_unit(in.spacing, "m"))
                     .set("shear_rate", with_unit(in.shear_rate, "1/s"))
                     .set("eta0", with_unit(in.eta0, "Pa s"))
                     .set("B", with_unit(in.B, "Pa"))
                     .set("rho0", with_unit(in.rho0, "kg/m^3")));
  j.set("laws_source", laws.source);
  j.set("dimensionless", Json::object().set("Re", p.Re).set("Ma", p.Ma).set("Ma_over_sqrt_Re", p.x19));
  // null where not predicted (the reasons are in "unavailable").
  j.set("predicted", Json::object()
                         .set("P_tot_over_Sigma_stiff", quantity(p.P_norm, p.P_norm_stderr, "1"))
                         .set("P_tot", quantity(p.P_tot, p.P_tot_stderr, "Pa"))
                         .set("density_error", quantity(p.density_error, p.density_error_stderr, "1"))
                         .set("I", quantity(p.I, p.I_stderr, "1"))
                         .set("S_pot_over_P_tot", quantity(p.pot_ratio, p.pot_ratio_stderr, "1"))
                         .set("eta_pot_over_eta0", quantity(p.eta_pot_over_eta0, p.eta_pot_stderr, "1"))
                         .set("eta_kin_over_eta0", quantity(p.eta_kin_over_eta0, p.eta_kin_stderr, "1"))
                         .set("S_diss_over_Sigma_shear_minus_1", quantity(p.diss_deviation, kNaN, "1")));
  j.set("below_threshold", p.below_threshold);
  j.set("unavailable", Json::array_of(p.unavailable));
  j.set("warnings", Json::array_of(p.warnings));
  return j;
}

}  // namespace sph
