#include "predict.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include <fmt/format.h>

#include "h5io.hpp"

namespace sph {

ScalingLaws load_scaling_laws(const std::string& path) {
  const h5::File f = h5::File::open(path);
  if (!f.has_attribute("schema") || f.read_attribute_string("schema") != "sphshear-analysis/1")
    throw std::runtime_error(fmt::format("{} is not an analysis file of `sphshear analyze`", path));
  ScalingLaws L;
  L.source = path;
  auto group = [&](const char* name, auto&& read) {
    if (!f.is_group(std::string("fits/") + name)) return false;
    read(f.open_group(std::string("fits/") + name));
    return true;
  };
  L.has_eq16 = group("eq16", [&](const h5::Group& g) { L.k = g.read_attribute_double("k"); });
  L.has_eq17 = group("eq17", [&](const h5::Group& g) {
    L.a = g.read_attribute_double("a");
    L.b = g.read_attribute_double("b");
  });
  L.has_eq18 = group("eq18", [&](const h5::Group& g) {
    L.mu_s = g.read_attribute_double("mu_s");
    L.I0 = g.read_attribute_double("I0");
  });
  L.has_eq19 = group("eq19", [&](const h5::Group& g) {
    L.beta_inert = g.read_attribute_double("beta_inert");
    L.beta_int = g.read_attribute_double("beta_int");
    L.m_int = g.read_attribute_double("m_int");
  });
  L.threshold = std::numeric_limits<double>::quiet_NaN();
  group("threshold", [&](const h5::Group& g) { L.threshold = g.read_attribute_double("value"); });
  const auto x19 = f.open_dataset("points/x19").read_doubles();
  const auto p = f.open_dataset("points/P_norm").read_doubles();
  const auto d = f.open_dataset("points/diss_dev").read_doubles();
  L.x19_min = x19.empty() ? 0.0 : *std::min_element(x19.begin(), x19.end());
  L.x19_max = x19.empty() ? 0.0 : *std::max_element(x19.begin(), x19.end());
  std::vector<std::pair<double, double>> pd;
  for (std::size_t i = 0; i < p.size(); ++i)
    if (p[i] > 0 && std::isfinite(d[i])) pd.emplace_back(p[i], d[i]);
  std::sort(pd.begin(), pd.end());
  for (const auto& [pp, dd] : pd) {
    L.p_points.push_back(pp);
    L.diss_points.push_back(dd);
  }
  return L;
}

Prediction predict(const ScalingLaws& L, const PredictInput& in) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  if (!(in.spacing > 0 && in.shear_rate > 0 && in.eta0 > 0 && in.B > 0 && in.rho0 > 0 && in.eos_exponent > 0))
    throw std::invalid_argument("predict: s, shear rate, eta0, B, rho0 and the EOS exponent must all be > 0");
  Prediction p{};
  const double cs = std::sqrt(in.eos_exponent * in.B / in.rho0);
  p.Re = in.rho0 * in.shear_rate * in.spacing * in.spacing / in.eta0;
  p.Ma = in.shear_rate * in.spacing / cs;
  p.x19 = p.Ma / std::sqrt(p.Re);
  if (!L.has_eq19) throw std::runtime_error(fmt::format("{} holds no fit of Eq. 19: nothing to predict from", L.source));
  const double x = p.x19;
  p.P_norm = 1.0 / (1.0 / (L.beta_inert * x * x) + 1.0 / (L.beta_int * std::pow(x, L.m_int)));
  p.P_tot = p.P_norm * in.eos_exponent * in.B;
  p.density_error = L.has_eq16 ? p.P_norm / L.k : nan;
  p.I = p.Ma / std::sqrt(p.P_norm);
  p.pot_ratio = L.has_eq18 ? L.mu_s + (1.0 - L.mu_s) / (L.I0 / p.P_norm + 1.0) : nan;
  // S_pot/Sigma_shear = (S_pot/P_tot) (P_tot/Sigma_stiff) (Sigma_stiff/Sigma_shear), Sigma_stiff/Sigma_shear = Re/Ma^2.
  p.eta_pot_over_eta0 = p.pot_ratio * p.P_norm * p.Re / (p.Ma * p.Ma);
  p.eta_kin_over_eta0 = L.has_eq17 ? L.a * std::pow(p.Re / p.I, L.b) : nan;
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
  if (x < L.x19_min || x > L.x19_max)
    p.warnings.push_back(fmt::format("Ma/Re^(1/2) = {:.3g} lies outside the fitted range {:.3g} .. {:.3g}: the laws "
                                     "are extrapolated",
                                     x, L.x19_min, L.x19_max));
  if (!L.has_eq16) p.warnings.push_back("no fit of Eq. 16: no density error");
  if (!L.has_eq17) p.warnings.push_back("no fit of Eq. 17: no kinetic viscosity");
  if (!L.has_eq18) p.warnings.push_back("no fit of Eq. 18: no potential viscosity");
  if (std::isnan(p.diss_deviation))
    p.warnings.push_back("the pressure lies outside the measured points: no dissipative-viscosity deviation");
  return p;
}

std::string format_prediction(const Prediction& p, const PredictInput& in, const ScalingLaws& L) {
  std::ostringstream out;
  out << fmt::format("sphshear prediction for s = {:g} m, shear rate = {:g} 1/s, eta0 = {:g} Pa s, B = {:g} Pa "
                     "(fits: {})\n",
                     in.spacing, in.shear_rate, in.eta0, in.B, L.source);
  out << fmt::format("  Re = {:.4g}, Ma = {:.4g}, Ma/Re^(1/2) = {:.4g}\n", p.Re, p.Ma, p.x19);
  out << fmt::format("  total pressure          P_tot/Sigma_stiff = {:.4g}  (P_tot = {:.4g} Pa; Eq. 19)\n", p.P_norm, p.P_tot);
  out << fmt::format("  density error           rho/rho0 - 1      = {:.4g}  (Eq. 16)\n", p.density_error);
  out << fmt::format("  inertial number         I                 = {:.4g}\n", p.I);
  out << fmt::format("  potential viscosity     eta_pot/eta0      = {:.4g}  (S_pot/P_tot = {:.4g}; Eq. 18)\n",
                     p.eta_pot_over_eta0, p.pot_ratio);
  out << fmt::format("  kinetic viscosity       |eta_kin|/eta0    = {:.4g}  (Eq. 17)\n", p.eta_kin_over_eta0);
  out << fmt::format("  dissipative viscosity   eta_diss/eta0 - 1 = {:.4g}  ({}; interpolated between measured points)\n",
                     p.diss_deviation,
                     std::isfinite(L.threshold)
                         ? fmt::format("{} the 0.5 % threshold P_tot/Sigma_stiff = {:.3g}", p.below_threshold ? "below" : "above", L.threshold)
                         : std::string("threshold unknown"));
  for (const std::string& w : p.warnings) out << "  warning: " << w << "\n";
  return out.str();
}

}  // namespace sph
