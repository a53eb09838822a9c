#include "study/calibrate.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <set>
#include <sstream>
#include <stdexcept>

#include <fmt/format.h>

#include "study/fits.hpp"
#include "io/number_format.hpp"
#include "sphshear_config.hpp"
#include "io/text_util.hpp"
#include "io/toml_text.hpp"

namespace sph {

LineFit weighted_line_fit(const std::vector<double>& x, const std::vector<double>& y, const std::vector<double>& sigma) {
  const std::size_t n = x.size();
  if (y.size() != n || sigma.size() != n)
    throw std::invalid_argument(fmt::format("weighted_line_fit: x, y and sigma have {}, {} and {} entries", n,
                                            y.size(), sigma.size()));
  if (n < 2) throw std::invalid_argument(fmt::format("weighted_line_fit: {} points: need at least 2", n));
  double S = 0, Sx = 0, Sy = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (!std::isfinite(x[i]) || !std::isfinite(y[i]))
      throw std::invalid_argument(fmt::format("weighted_line_fit: point {} ({}, {}) is not finite", i, x[i], y[i]));
    if (!(std::isfinite(sigma[i]) && sigma[i] > 0))
      throw std::invalid_argument(
          fmt::format("weighted_line_fit: sigma[{}] = {} is not a positive finite number", i, sigma[i]));
    const double w = 1.0 / (sigma[i] * sigma[i]);
    S += w;
    Sx += w * x[i];
    Sy += w * y[i];
  }
  // Centred at the weighted mean of x, so that x ~ 20 with a spread of 10 % costs no digits.
  const double xm = Sx / S, ym = Sy / S;
  double Stt = 0, Sty = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double w = 1.0 / (sigma[i] * sigma[i]), t = x[i] - xm;
    Stt += w * t * t;
    Sty += w * t * (y[i] - ym);
  }
  if (!(Stt > 0)) throw std::invalid_argument("weighted_line_fit: all x are equal: the slope is undetermined");
  LineFit f;
  f.n_points = static_cast<int>(n);
  f.c1 = Sty / Stt;
  f.c0 = ym - f.c1 * xm;
  f.var_c1 = 1.0 / Stt;
  f.var_c0 = 1.0 / S + xm * xm / Stt;
  f.cov_c0_c1 = -xm / Stt;
  for (std::size_t i = 0; i < n; ++i) {
    const double r = (y[i] - f.c0 - f.c1 * x[i]) / sigma[i];
    f.chi2 += r * r;
  }
  f.dof = f.n_points - 2;
  f.p_value = f.dof > 0 ? fit::chi2_p_value(f.chi2, f.dof) : std::numeric_limits<double>::quiet_NaN();
  return f;
}

LineRoot solve_line(const LineFit& f, double target) {
  LineRoot r;
  if (f.c1 == 0.0) return r;
  r.x = (target - f.c0) / f.c1;
  const double g0 = -1.0 / f.c1, g1 = -r.x / f.c1;
  const double var = g0 * g0 * f.var_c0 + g1 * g1 * f.var_c1 + 2.0 * g0 * g1 * f.cov_c0_c1;
  r.stderr_unscaled = std::sqrt(std::max(0.0, var));
  r.scale = f.dof > 0 ? std::sqrt(std::max(1.0, f.chi2 / f.dof)) : 1.0;
  r.stderr_ = r.stderr_unscaled * r.scale;
  return r;
}

namespace {

std::string override_key(const std::string& item) {
  const std::string key = item.substr(0, item.find('='));
  const auto first = key.find_first_not_of(" \t"), last = key.find_last_not_of(" \t");
  return first == std::string::npos ? std::string() : key.substr(first, last - first + 1);
}

std::string member_file(const std::string& dir, double xi, std::int64_t seed) {
  const std::string name = fmt::format("xi{:.6g}-seed{}.h5", xi, seed);
  return dir.empty() ? name : (std::filesystem::path(dir) / name).string();
}

}  // namespace

Config calibration_base(const CalibrateOptions& o) {
  if (!(o.h_over_s > 0 && o.h_over_s <= 3.0))
    throw ConfigError(fmt::format("--h-over-s = {} is out of range (allowed: (0, 3])", o.h_over_s));
  if (o.seeds < 1) throw ConfigError(fmt::format("--seeds = {} is out of range (allowed: an integer >= 1)", o.seeds));
  if (!(std::isfinite(o.xi0) && o.xi0 > 0))
    throw ConfigError(fmt::format("--xi0 = {} is out of range (allowed: > 0)", o.xi0));
  if (!std::isnan(o.total_strain) && !(o.total_strain > 0 && o.total_strain <= 1e6))
    throw ConfigError(fmt::format("--total-strain = {} is out of range (allowed: (0, 1e6])", o.total_strain));
  if (o.xi_factors.size() < 2)
    throw ConfigError("calibrate needs at least two xi factors (a line through one xi is undetermined)");
  for (double f : o.xi_factors)
    if (!(std::isfinite(f) && f > 0)) throw ConfigError(fmt::format("xi factor {} is not a positive number", f));
  for (const std::string& item : o.overrides) {
    const std::string key = override_key(item);
    if (key == "fluid.xi")
      throw ConfigError(fmt::format("--set {}: calibrate sets fluid.xi itself (xi0 times 0.9, 1.0, 1.1); choose xi0 "
                                    "with --xi0",
                                    item));
    if (key == "output.file")
      throw ConfigError(fmt::format("--set {}: calibrate names each member's run file itself; choose the "
                                    "directory with --out-dir",
                                    item));
    if (key == "particles.h_over_s")
      throw ConfigError(fmt::format("--set {}: use --h-over-s to choose h/s", item));
  }
  Config c = default_config();
  apply_overrides(c, o.overrides);
  c.particles.h_over_s = o.h_over_s;
  if (!std::isnan(o.total_strain)) c.shear.total_strain = o.total_strain;
  validate(c);
  return c;
}

std::vector<Config> calibration_members(const CalibrateOptions& o) {
  const Config base = calibration_base(o);
  std::vector<Config> out;
  for (double f : o.xi_factors)
    for (int j = 0; j < o.seeds; ++j) {
      Config c = base;
      c.fluid.xi = o.xi0 * f;
      c.packing.seed = base.packing.seed + j;
      c.output.file = member_file(o.out_dir, c.fluid.xi, c.packing.seed);
      validate(c);
      out.push_back(c);
    }
  return out;
}

void fit_calibration(Calibration& cal) {
  cal.warnings.clear();
  cal.fitted = false;
  cal.fit = LineFit{};
  cal.root = LineRoot{};
  const Derived d = derive(cal.base);
  cal.Re = d.Re;
  cal.Ma = d.Ma;
  const double limit = cal.options.low_pressure_limit;
  std::vector<double> x, y, s;
  std::string high, negative;
  int n_high = 0, n_negative = 0;
  for (const CalibrationMember& m : cal.members) {
    const std::string who = fmt::format("xi = {:.6g}, seed {}", m.xi, m.seed);
    if (!m.ok) {
      cal.warnings.push_back(fmt::format("member {} failed: {}", who, m.error));
      continue;
    }
    if (!(std::isfinite(m.r) && std::isfinite(m.r_stderr) && m.r_stderr > 0)) {
      cal.warnings.push_back(fmt::format("member {}: S_diss/Sigma_shear = {} ± {} is not usable (too few samples?); "
                                         "left out of the fit",
                                         who, m.r, m.r_stderr));
      continue;
    }
    x.push_back(m.xi);
    y.push_back(m.r);
    s.push_back(m.r_stderr);
    if (m.P_norm > limit) {
      high += fmt::format("{}{}: {:.3g}", n_high ? "; " : "", who, m.P_norm);
      ++n_high;
    } else if (m.P_norm < -limit) {
      negative += fmt::format("{}{}: {:.3g}", n_negative ? "; " : "", who, m.P_norm);
      ++n_negative;
    }
  }
  if (n_high > 0)
    cal.warnings.push_back(fmt::format("P_tot/Sigma_stiff is above {:g} in {} member(s) ({}): outside the "
                                       "low-pressure regime the paper's calibration refers to; lower the pressure "
                                       "(e.g. a stiffer fluid, --set fluid.B=...)",
                                       limit, n_high, high));
  if (n_negative > 0)
    cal.warnings.push_back(fmt::format("P_tot/Sigma_stiff is below -{:g} in {} member(s) ({}): a negative mean "
                                       "pressure, left from the packed state's resting pressure (docs/physics.md, "
                                       "note 9), not the shear-induced pressure of the paper's regime",
                                       limit, n_negative, negative));
  if (cal.base.packing.start == "lattice" && cal.base.packing.perturbation == 0.0)
    cal.warnings.push_back("packing.start = \"lattice\" with packing.perturbation = 0: a perfect lattice stays a "
                           "lattice and measures no implicit viscosity (docs/physics.md, note 8)");
  else if (cal.base.packing.start == "lattice")
    cal.warnings.push_back("packing.start = \"lattice\": a perturbed lattice packs back close to a crystal, and "
                           "the sheared state remembers it (docs/initial-state.md); the default random start "
                           "does not");
  const std::set<double> distinct(x.begin(), x.end());
  if (distinct.size() < 2) {
    cal.warnings.push_back(fmt::format("{} usable member(s) at {} distinct xi: no line can be fitted", x.size(),
                                       distinct.size()));
    return;
  }
  cal.fit = weighted_line_fit(x, y, s);
  cal.root = solve_line(cal.fit, 1.0);
  cal.fitted = true;
  cal.xi_min = *distinct.begin();
  cal.xi_max = *distinct.rbegin();
  // Per-seed lines, as a check of the error for members that share their packing.
  cal.seed_ids.clear();
  cal.seed_xi.clear();
  cal.seed_spread_stderr = std::numeric_limits<double>::quiet_NaN();
  std::set<std::int64_t> seeds;
  for (const CalibrationMember& m : cal.members) seeds.insert(m.seed);
  for (std::int64_t seed : seeds) {
    std::vector<double> xs, ys, ss;
    for (const CalibrationMember& m : cal.members)
      if (m.seed == seed && m.ok && std::isfinite(m.r) && std::isfinite(m.r_stderr) && m.r_stderr > 0) {
        xs.push_back(m.xi);
        ys.push_back(m.r);
        ss.push_back(m.r_stderr);
      }
    if (std::set<double>(xs.begin(), xs.end()).size() < 2) continue;
    cal.seed_ids.push_back(seed);
    cal.seed_xi.push_back(solve_line(weighted_line_fit(xs, ys, ss), 1.0).x);
  }
  if (cal.seed_xi.size() >= 2) {
    const double n = static_cast<double>(cal.seed_xi.size());
    double mean = 0, var = 0;
    for (double v : cal.seed_xi) mean += v / n;
    for (double v : cal.seed_xi) var += (v - mean) * (v - mean) / (n - 1);
    cal.seed_spread_stderr = std::sqrt(var / n);
    if (cal.seed_spread_stderr > cal.root.stderr_)
      cal.warnings.push_back(fmt::format("the per-seed values of xi* scatter more than the fit's error says: their "
                                         "standard error {:.2g} exceeds {:.2g} (members of one seed share their "
                                         "packing, so their errors are correlated); more --seeds would tell",
                                         cal.seed_spread_stderr, cal.root.stderr_));
  }
  if (!(cal.fit.c1 > 0))
    cal.warnings.push_back(fmt::format("the fitted slope dr/dxi = {:.3g} ± {:.2g} is not positive: S_diss should grow "
                                       "with xi; the members' errors are too large for a calibration (run longer, "
                                       "--total-strain, or more --seeds)",
                                       cal.fit.c1, std::sqrt(cal.fit.var_c1)));
  if (!(cal.root.x >= cal.xi_min && cal.root.x <= cal.xi_max))
    cal.warnings.push_back(fmt::format("xi* = {:.4g} lies outside the sampled range {:.4g} .. {:.4g}: it is "
                                       "extrapolated; run again with --xi0 {:.4g}",
                                       cal.root.x, cal.xi_min, cal.xi_max, cal.root.x));
}

Calibration run_calibration(const CalibrateOptions& o) {
  Calibration cal;
  cal.options = o;
  cal.base = calibration_base(o);
  const std::vector<Config> configs = calibration_members(o);
  for (const Config& c : configs) {
    const Derived d = derive(c);
    if (d.n_steps > c.run.step_limit && !(o.allow_long || c.run.allow_long))
      throw RunError(fmt::format("each member needs {} steps, above run.step_limit = {}; allow it with --allow-long "
                                 "or --set run.allow_long=true",
                                 d.n_steps, c.run.step_limit),
                     3);
  }
  if (o.run.write_file && !o.out_dir.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(o.out_dir, ec);
    if (ec) throw RunError(fmt::format("cannot create --out-dir '{}': {}", o.out_dir, ec.message()), 5);
  }
  cal.created_utc = utc_now();
  RunOptions ro = o.run;
  ro.allow_long = true;  // checked above
  ro.overwrite = true;   // the members' files in --out-dir are calibrate's own (other files are still refused)
  std::vector<MemberOutcome> out;
  try {
    out = run_ensemble_default(configs, ro);
  } catch (const std::invalid_argument& e) {
    throw ConfigError(e.what());
  }
  for (std::size_t k = 0; k < configs.size(); ++k) {
    CalibrationMember m;
    m.xi = configs[k].fluid.xi;
    m.seed = configs[k].packing.seed;
    m.ok = out[k].ok;
    m.error = out[k].error;
    const RunSummary& s = out[k].summary;
    m.file = s.file;
    if (m.ok) {
      const Derived& d = s.derived;
      m.r = s.results.S_diss.value / d.Sigma_shear;
      m.r_stderr = s.results.S_diss.stderr_ / d.Sigma_shear;
      m.P_norm = s.results.P_tot.value / d.Sigma_stiff;
      m.P_norm_stderr = s.results.P_tot.stderr_ / d.Sigma_stiff;
      m.resting_P_norm = s.packing.resting_pressure / d.Sigma_stiff;
      m.steps = s.steps;
      m.wall_seconds = s.wall_seconds;
    }
    cal.members.push_back(m);
  }
  fit_calibration(cal);
  return cal;
}

namespace {

std::string overrides_text(const std::vector<std::string>& v) {
  std::string s;
  for (const std::string& o : v) s += ", --set " + o;
  return s;
}

}  // namespace

std::string format_calibration(const Calibration& c) {
  std::ostringstream out;
  const Config& b = c.base;
  out << fmt::format("sphshear calibrate: xi for S_diss/Sigma_shear = 1 at h/s = {:g}\n", b.particles.h_over_s);
  out << fmt::format("  case: embedded default input, packing.start = {}{}{}; Re = {:.4g}, Ma = {:.4g}, "
                     "N = {}, total strain {:g}\n",
                     b.packing.start,
                     b.packing.start == "lattice" ? fmt::format(" (perturbation {:g})", b.packing.perturbation)
                                                  : std::string(),
                     overrides_text(c.options.overrides), c.Re, c.Ma,
                     b.particles.n_per_side * b.particles.n_per_side * b.particles.n_per_side, b.shear.total_strain);
  out << fmt::format("  {:>10} {:>6} {:>26} {:>24} {:>14} {:>7}  {}\n", "xi", "seed", "r = S_diss/Sigma_shear",
                     "P_tot/Sigma_stiff", "resting P/Sst", "steps", "run file");
  for (const CalibrationMember& m : c.members) {
    if (m.ok)
      out << fmt::format("  {:>10.6g} {:>6} {:>26} {:>24} {:>14.3g} {:>7}  {}\n", m.xi, m.seed,
                         with_error(m.r, m.r_stderr), with_error(m.P_norm, m.P_norm_stderr), m.resting_P_norm, m.steps, m.file);
    else
      out << fmt::format("  {:>10.6g} {:>6}  failed: {}\n", m.xi, m.seed, m.error);
  }
  if (c.fitted) {
    const LineFit& f = c.fit;
    out << fmt::format("  fit r = c0 + c1 xi (weighted least squares, {} members): c0 = {}, c1 = {} (correlation "
                       "{:.4f})\n",
                       f.n_points, with_error(f.c0, std::sqrt(f.var_c0)), with_error(f.c1, std::sqrt(f.var_c1)),
                       f.cov_c0_c1 / std::sqrt(f.var_c0 * f.var_c1));
    out << fmt::format("  goodness of fit: chi2/dof = {:.3g}/{}, p = {:.3g}\n", f.chi2, f.dof, f.p_value);
    out << fmt::format("  xi* = {}  (r = 1; error from the members' errors {:.2g}, times "
                       "sqrt(max(1, chi2/dof)) = {:.3g}; sampled xi {:.4g} .. {:.4g})\n",
                       with_error(c.root.x, c.root.stderr_), c.root.stderr_unscaled, c.root.scale, c.xi_min, c.xi_max);
    if (!c.seed_xi.empty()) {
      std::string per;
      for (std::size_t i = 0; i < c.seed_xi.size(); ++i)
        per += fmt::format("{}{:.4f} (seed {})", i ? ", " : "", c.seed_xi[i], c.seed_ids[i]);
      out << "  per seed: xi* = " << per;
      if (std::isfinite(c.seed_spread_stderr))
        out << fmt::format("; standard error of their mean {:.2g}", c.seed_spread_stderr);
      out << "\n";
    }
  } else {
    out << "  xi* not determined (see the warnings)\n";
  }
  for (const std::string& w : c.warnings) out << "  warning: " << w << "\n";
  return out.str();
}

std::string calibration_to_toml(const Calibration& c) {
  using toml_text::number;
  using toml_text::quoted;
  auto strings = [](const std::vector<std::string>& v) {
    std::string s = "[";
    for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + quoted(v[i]);
    return s + "]";
  };
  auto numbers = [](const std::vector<double>& v) {
    std::string s = "[";
    for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + number(v[i]);
    return s + "]";
  };
  std::ostringstream out;
  out << "# sphshear calibrate: the Cleary coefficient xi for S_diss/Sigma_shear = 1 (docs/calibrate.md).\n";
  out << "schema = \"sphshear-calibrate/1\"\n";
  out << "created_utc = " << quoted(c.created_utc) << "\n";
  out << "code_version = " << quoted(SPHSHEAR_VERSION_STRING) << "\n";
  out << "h_over_s = " << number(c.base.particles.h_over_s) << "\n";
  out << "fitted = " << (c.fitted ? "true" : "false") << "\n";
  out << "xi = " << number(c.root.x) << "\n";
  out << "xi_stderr = " << number(c.root.stderr_) << "      # times sqrt(max(1, chi2/dof))\n";
  out << "xi_stderr_unscaled = " << number(c.root.stderr_unscaled) << "\n";
  out << "xi_sampled = " << numbers({c.xi_min, c.xi_max}) << "\n";
  out << "seed_xi = " << numbers(c.seed_xi) << "      # xi* of each seed's own line\n";
  {
    std::vector<std::string> ids;
    for (std::int64_t id : c.seed_ids) ids.push_back(std::to_string(id));
    std::string s = "[";
    for (std::size_t i = 0; i < ids.size(); ++i) s += (i ? ", " : "") + ids[i];
    out << "seed_ids = " << s << "]\n";
  }
  out << "seed_spread_stderr = " << number(c.seed_spread_stderr) << "  # stddev/sqrt(n) of seed_xi (nan below 2 seeds)\n";
  out << "warnings = " << strings(c.warnings) << "\n";
  out << "\n[fit]  # r = S_diss/Sigma_shear = c0 + c1 xi; covariance from the members' errors (unscaled)\n";
  out << fmt::format("c0 = {}\nc1 = {}\nvar_c0 = {}\nvar_c1 = {}\ncov_c0_c1 = {}\nchi2 = {}\ndof = {}\np_value = {}\n"
                     "n_points = {}\nscale = {}\n",
                     number(c.fit.c0), number(c.fit.c1), number(c.fit.var_c0), number(c.fit.var_c1),
                     number(c.fit.cov_c0_c1), number(c.fit.chi2), c.fit.dof, number(c.fit.p_value), c.fit.n_points,
                     number(c.root.scale));
  out << "\n[case]\n";
  out << "overrides = " << strings(c.options.overrides) << "\n";
  out << fmt::format("xi0 = {}\nxi_factors = {}\nseeds = {}\nfirst_seed = {}\ntotal_strain = {}\nRe = {}\nMa = {}\n",
                     number(c.options.xi0), numbers(c.options.xi_factors), c.options.seeds, c.base.packing.seed,
                     number(c.base.shear.total_strain), number(c.Re), number(c.Ma));
  out << "low_pressure_limit = " << number(c.options.low_pressure_limit) << "\n";
  out << "input = " << quoted(to_toml(c.base)) << "  # the base input (fluid.xi, packing.seed, output.file per member)\n";
  for (const CalibrationMember& m : c.members) {
    out << "\n[[member]]\n";
    out << fmt::format("xi = {}\nseed = {}\nok = {}\n", number(m.xi), m.seed, m.ok ? "true" : "false");
    if (!m.ok) out << "error = " << quoted(m.error) << "\n";
    out << "file = " << quoted(m.file) << "\n";
    out << fmt::format("r = {}\nr_stderr = {}\nP_norm = {}\nP_norm_stderr = {}\nresting_P_norm = {}\nsteps = {}\n"
                       "wall_seconds = {}\n",
                       number(m.r), number(m.r_stderr), number(m.P_norm), number(m.P_norm_stderr),
                       number(m.resting_P_norm), m.steps, number(m.wall_seconds));
  }
  return out.str();
}

}  // namespace sph
