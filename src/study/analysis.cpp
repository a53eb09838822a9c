#include "study/analysis.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>

#include <unistd.h>

#include <fmt/format.h>

#include "engine/averaging.hpp"
#include "io/config.hpp"
#include "io/file_safety.hpp"
#include "io/h5io.hpp"
#include "io/number_format.hpp"
#include "io/provenance.hpp"
#include "laws/laws.hpp"
#include "sphshear_config.hpp"

namespace sph {

namespace {

using laws::Law;

// "Eq. 16"
const char* label(Law law) { return laws::info(law).label.c_str(); }

}  // namespace

Analysis analyze_sweep_points(const SweepPoints& points, Arrangement branch) {
  Analysis a = analyze_points(points.classes);
  a.seed_points = points.seeds;
  a.branch = branch;
  for (const AnalysisPoint& c : points.classes) {
    std::map<Arrangement, std::vector<AnalysisPoint>> by;
    for (const AnalysisPoint& p : points.seeds)
      if (p.class_id == c.class_id) by[p.arrangement].push_back(p);
    if (by.size() < 2) continue;
    BranchSplit split;
    split.class_id = c.class_id;
    for (const auto& [arr, seeds] : by) {
      split.branches.push_back(combine_seed_points(seeds));
      std::vector<std::int64_t> m;
      for (const AnalysisPoint& p : seeds) m.push_back(p.seed);
      split.members.push_back(m);
    }
    a.branches.push_back(split);
  }
  for (const AnalysisPoint& c : a.points)
    if (!std::isnan(c.max_abs_drift) && c.max_abs_drift > kDriftLimit)
      a.notes.push_back(fmt::format("class {}: a run drifts by {:.2g} combined standard errors between the halves of "
                                    "its averaging window (limit {:g}): not stationary, its averages depend on the "
                                    "window (docs/analysis.md)",
                                    c.class_id, c.max_abs_drift, kDriftLimit));
  return a;
}

Analysis analyze_points(const std::vector<AnalysisPoint>& points) {
  Analysis a;
  a.points = points;
  std::vector<double> rho, rho_e, p, p_e, rei, rei_e, kin, kin_e, J, J_e, pot, pot_e, x19, diss, diss_e;
  for (const AnalysisPoint& q : points) {
    rho.push_back(q.rho_dev);
    rho_e.push_back(q.rho_dev_stderr);
    p.push_back(q.P_norm);
    p_e.push_back(q.P_norm_stderr);
    rei.push_back(q.Re_over_I);
    rei_e.push_back(q.Re_over_I_stderr);
    kin.push_back(q.kin);
    kin_e.push_back(q.kin_stderr);
    J.push_back(q.J);
    J_e.push_back(q.J_stderr);
    pot.push_back(q.pot_ratio);
    pot_e.push_back(q.pot_ratio_stderr);
    x19.push_back(q.x19);
    diss.push_back(q.diss_dev + 1.0);
    diss_e.push_back(q.diss_dev_stderr);
  }
  auto attempt = [&](const char* what, auto&& f) {
    try {
      f();
    } catch (const std::exception& e) {
      a.notes.push_back(fmt::format("{}: not fitted ({})", what, e.what()));
    }
  };
  // A fit that ran but did not converge is reported and left out (no curve, no prediction from it).
  auto keep = [&](const char* what, auto& fit) {
    if (fit && !fit->fit.converged) {
      a.notes.push_back(fmt::format("{}: fit did not converge ({}); left out", what, fit->fit.message));
      fit.reset();
    }
  };
  attempt(label(Law::eq16), [&] { a.eq16 = fit::fit_eq16_pressure_density(rho, rho_e, p, p_e); });
  attempt(label(Law::eq17), [&] { a.eq17 = fit::fit_eq17_kinetic_stress(rei, rei_e, kin, kin_e); });
  attempt(label(Law::eq18), [&] { a.eq18 = fit::fit_eq18_potential_stress(J, J_e, pot, pot_e); });
  attempt(label(Law::eq19), [&] { a.eq19 = fit::fit_eq19_pressure(x19, p, p_e); });
  keep(label(Law::eq16), a.eq16);
  keep(label(Law::eq17), a.eq17);
  keep(label(Law::eq18), a.eq18);
  keep(label(Law::eq19), a.eq19);
  a.threshold = fit::dissipative_threshold(p, diss, diss_e);
  return a;
}

namespace {

// One law of an analysis: its fit, and its parameters in the order of laws::parameter_names (fit = nullptr: the
// law was not fitted).
struct FittedLaw {
  const fit::FitResult* fit = nullptr;
  int n_used = 0, n_skipped = 0;
  std::vector<const fit::FitParameter*> parameters;
};
FittedLaw fitted_law(const Analysis& a, Law law) {
  FittedLaw f;
  auto take = [&](const auto& eq, std::vector<const fit::FitParameter*> parameters) {
    f.fit = &eq.fit;
    f.n_used = eq.n_used;
    f.n_skipped = eq.n_skipped;
    f.parameters = std::move(parameters);
  };
  switch (law) {
    case Law::eq16:
      if (a.eq16) take(*a.eq16, {&a.eq16->k});
      break;
    case Law::eq17:
      if (a.eq17) take(*a.eq17, {&a.eq17->a, &a.eq17->b});
      break;
    case Law::eq18:
      if (a.eq18) take(*a.eq18, {&a.eq18->mu_s, &a.eq18->I0});
      break;
    case Law::eq19:
      if (a.eq19) take(*a.eq19, {&a.eq19->beta_inert, &a.eq19->beta_int, &a.eq19->m_int, &a.eq19->x_c});
      break;
  }
  return f;
}

// The fit statistics of a law and the scaled covariance of the parameters predict uses, picked from the fit's
// covariance by name (a fit with more parameters, e.g. Eq. 16 with an intercept, gives the marginal block).
LawFitInfo fit_info(const fit::FitResult& r, int n_used, const char* law) {
  LawFitInfo info;
  info.n_points = n_used;
  info.dof = r.dof;
  info.chi2 = r.chi2;
  info.p_value = r.p_value;
  const std::vector<std::string>& names = law_covariance_parameters(law);
  std::vector<std::size_t> at;
  for (const std::string& name : names) {
    const auto it = std::find(r.names.begin(), r.names.end(), name);
    if (it == r.names.end()) return info;  // not a fit of this law's parameters: no covariance
    at.push_back(static_cast<std::size_t>(it - r.names.begin()));
  }
  const std::size_t m = r.names.size();
  if (r.covariance_scaled.size() != m * m) return info;
  for (const std::size_t i : at)
    for (const std::size_t j : at) info.covariance.push_back(r.covariance_scaled[i * m + j]);
  return info;
}

// The analysis note of an absent law ("Eq. 17: fit did not converge (...); left out" -> "fit did not ...").
std::string absent_note(const Analysis& a, const std::string& law) {
  const std::string prefix = law + ": ";
  for (const std::string& n : a.notes)
    if (n.rfind(prefix, 0) == 0) return n.substr(prefix.size());
  return "not fitted";
}

// A law for a cell of a Markdown table, where "|" ends the cell: |X| is written abs(X) (a lone "|" as "\|").
std::string markdown_cell(const std::string& text) {
  std::string out;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const std::size_t close = text[i] == '|' ? text.find('|', i + 1) : std::string::npos;
    if (close == std::string::npos) {
      out += text[i] == '|' ? std::string("\\|") : std::string(1, text[i]);
      continue;
    }
    out += "abs(" + text.substr(i + 1, close - i - 1) + ")";
    i = close;
  }
  return out;
}

void write_fit_attrs(const h5::Group& g, const fit::FitResult& r, int n_points) {
  g.write_attribute("chi2", r.chi2);
  g.write_attribute("dof", static_cast<std::int64_t>(r.dof));
  g.write_attribute("reduced_chi2", r.reduced_chi2);
  g.write_attribute("p_value", r.p_value);
  g.write_attribute("n_points", static_cast<std::int64_t>(n_points));
  g.write_attribute("converged", static_cast<std::int64_t>(r.converged ? 1 : 0));
}
void write_param(const h5::Group& g, const std::string& name, const fit::FitParameter& p) {
  g.write_attribute(name, p.value);
  g.write_attribute(name + "_stderr", p.stderr_);
}

// The chi2/dof-scaled covariance of the law's parameters (the one of its _stderr values) as an n x n attribute,
// row-major, with covariance_parameters naming the order ("beta_inert, beta_int, m_int"), for predict's
// propagation of errors. Not written if the fit had no such covariance.
void write_covariance(const h5::Group& g, const char* law, const LawFitInfo& info) {
  const std::vector<std::string>& names = law_covariance_parameters(law);
  const hsize_t n = names.size();
  if (info.covariance.size() != n * n) return;
  g.write_attribute("covariance", info.covariance, {n, n});
  std::string order;
  for (const std::string& name : names) order += (order.empty() ? "" : ", ") + name;
  g.write_attribute("covariance_parameters", order);
}

std::string pm(const fit::FitParameter& p) { return with_error(p.value, p.stderr_); }
std::string gof(const fit::FitResult& r) {
  return fmt::format("chi2/dof = {:.3g}/{} = {:.3g}, p = {:.3g}", r.chi2, r.dof, r.reduced_chi2, r.p_value);
}

}  // namespace

ScalingLaws scaling_laws_from_analysis(const Analysis& a, const std::string& source) {
  ScalingLaws L;
  L.source = source;
  for (const ScalingLawFields& law : scaling_law_fields()) {
    const laws::LawInfo& about = laws::info(law.law);
    const FittedLaw f = fitted_law(a, law.law);
    L.*law.present = f.fit != nullptr;
    if (!f.fit) {
      (L.*law.fit).note = absent_note(a, about.label);
      continue;
    }
    for (std::size_t j = 0; j < f.parameters.size(); ++j) {
      L.*law.value[j] = f.parameters[j]->value;
      L.*law.stderr_[j] = f.parameters[j]->stderr_;
    }
    L.*law.fit = fit_info(*f.fit, f.n_used, about.key.c_str());
  }
  L.threshold = a.threshold.threshold;
  L.threshold_lower = a.threshold.lower;
  L.threshold_upper = a.threshold.upper;
  L.threshold_status = fit::to_string(a.threshold.status);
  std::vector<double> x19, p, d;
  for (const AnalysisPoint& q : a.points) {
    x19.push_back(q.x19);
    p.push_back(q.P_norm);
    d.push_back(q.diss_dev);
  }
  set_measured_points(L, x19, p, d);
  return L;
}

std::string format_analysis_report(const Analysis& a, const std::string& source) {
  std::ostringstream out;
  out << "# Scaling laws of the implicit viscosities: fitted values\n\n";
  out << fmt::format("Source: `{}`, {} complete classes of equal (Re, Ma). Standard errors are scaled by "
                     "sqrt(chi2/dof) (docs/analysis.md).\n\n",
                     source, a.points.size());
  out << "| law | fitted | paper | goodness of fit |\n|---|---|---|---|\n";
  for (const laws::LawInfo& law : laws::all()) {
    const FittedLaw f = fitted_law(a, law.law);
    if (!f.fit) continue;
    const std::vector<std::string> names = laws::parameter_names(law);
    std::string values;
    for (std::size_t j = 0; j < names.size(); ++j)
      values += fmt::format("{}{} = {}", j ? ", " : "", names[j], pm(*f.parameters[j]));
    out << fmt::format("| {}, {} | {} | {} | {} ({} points) |\n", law.label, markdown_cell(laws::statement(law)),
                       values, law.paper, gof(*f.fit), f.n_used);
  }
  out << fmt::format("| S_diss within 0.5 % of Sigma_shear below P_tot/Sigma_stiff | {} ({}; bracket {:.3g} .. {:.3g}) "
                     "| ~1e-3 | {} points |\n",
                     std::isfinite(a.threshold.threshold) ? fmt::format("{:.3g}", a.threshold.threshold) : "-",
                     fit::to_string(a.threshold.status), a.threshold.lower, a.threshold.upper, a.threshold.n_used);
  for (const std::string& n : a.notes) out << "\n- " << n;
  if (a.branch != Arrangement::Unknown)
    out << fmt::format("\n\nThe fits use the seeds on the {} branch only.", to_string(a.branch));
  out << "\n\n## Points\n\nEach class is the mean over its seeds; its standard errors include the spread between "
         "seeds (docs/analysis.md). spread: the S_diss standard deviation between seeds over the rms within-run "
         "error (about 1 when the seeds differ by time-averaging noise only). drift: the largest |drift| of its "
         "runs, in combined standard errors.\n\n"
         "| class | Re | Ma | seeds | rho/rho0 - 1 | P_tot/Sigma_stiff | S_diss/Sigma_shear - 1 | "
         "S_kin/Sigma_shear | Re/I | S_pot/P_tot | Ma/Re^(1/2) | spread | drift | arrangement |\n"
         "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const AnalysisPoint& q : a.points)
    out << fmt::format("| {} | {:.3g} | {:.3g} | {} | {} | {} | {} | {} | {} | {} | {:.3g} | {:.2g} | {:.2g}{} | {} |\n",
                       q.class_id, q.Re, q.Ma, q.seeds, with_error(q.rho_dev, q.rho_dev_stderr),
                       with_error(q.P_norm, q.P_norm_stderr), with_error(q.diss_dev, q.diss_dev_stderr),
                       with_error(q.kin, q.kin_stderr), with_error(q.Re_over_I, q.Re_over_I_stderr),
                       with_error(q.pot_ratio, q.pot_ratio_stderr), q.x19, q.diss_spread, q.max_abs_drift,
                       q.max_abs_drift > kDriftLimit ? " (drifts)" : "", to_string(q.arrangement));
  if (!a.branches.empty()) {
    out << "\n## Classes on two branches\n\nSeeds of these classes end in different arrangements; each branch's "
           "seeds are combined apart.\n\n| class | branch | seeds (packing.seed) | fraction | P_tot/Sigma_stiff | "
           "S_diss/Sigma_shear - 1 | S_kin/Sigma_shear | S_pot/P_tot |\n|---|---|---|---|---|---|---|---|\n";
    for (const BranchSplit& b : a.branches) {
      int total = 0;
      for (const AnalysisPoint& q : b.branches) total += q.seeds;
      for (std::size_t k = 0; k < b.branches.size(); ++k) {
        const AnalysisPoint& q = b.branches[k];
        std::string members;
        for (std::int64_t m : b.members[k]) members += (members.empty() ? "" : ", ") + std::to_string(m);
        out << fmt::format("| {} | {} | {} | {:.2f} | {} | {} | {} | {} |\n", b.class_id, to_string(q.arrangement),
                           members, static_cast<double>(q.seeds) / total, with_error(q.P_norm, q.P_norm_stderr),
                           with_error(q.diss_dev, q.diss_dev_stderr), with_error(q.kin, q.kin_stderr),
                           with_error(q.pot_ratio, q.pot_ratio_stderr));
      }
    }
  }
  return out.str();
}

void write_analysis(const Analysis& a, const std::string& prefix, const std::string& source,
                    const std::string& laws_source_in) {
  const std::string laws_source = laws_source_in.empty() ? "analysis of " + source : laws_source_in;
  const ScalingLaws fitted = scaling_laws_from_analysis(a, laws_source);
  // Every output is checked before any is written: an earlier analysis is replaced, anything else (the sweep
  // file itself, a file of another kind) is refused. Each is written beside its place and renamed into it.
  check_output(prefix + ".h5", "--out", true, "sphshear-analysis/1", {source});
  check_output(prefix + ".csv", "--out", true, "", {source}, "class_id,Re,Ma,");
  check_output(prefix + ".md", "--out", true, "", {source}, "# Scaling laws of the implicit viscosities");
  check_output(prefix + ".laws.toml", "--out", true, "", {source}, "# sphshear scaling laws");
  const std::string h5_tmp = fmt::format("{}.h5.tmp-{}", prefix, static_cast<long>(getpid()));
  {
    h5::File f = h5::File::create(h5_tmp);
    f.write_attribute("schema", std::string("sphshear-analysis/1"));
    f.write_attribute("source", source);
    f.write_attribute("laws_source", laws_source);
    f.write_attribute("branch", std::string(to_string(a.branch)));
    // The classes (points) and, in seed_points, the seeds behind them, with the same columns.
    auto write_points = [&](const h5::Group& g, const std::vector<AnalysisPoint>& pts) {
    const hsize_t n = pts.size();
    auto column = [&](const char* name, double AnalysisPoint::*member) {
      std::vector<double> v;
      for (const AnalysisPoint& q : pts) v.push_back(q.*member);
      g.write_dataset(name, v, {n});
    };
    std::vector<std::int64_t> ids, seeds, seed, arrangement;
    for (const AnalysisPoint& q : pts) {
      ids.push_back(q.class_id);
      seeds.push_back(q.seeds);
      seed.push_back(q.seed);
      arrangement.push_back(static_cast<std::int64_t>(q.arrangement));
    }
    g.write_dataset("class_id", ids, {n});
    g.write_dataset("seeds", seeds, {n});
    g.write_dataset("seed", seed, {n});
    g.write_dataset("arrangement", arrangement, {n});
    column("diss_spread", &AnalysisPoint::diss_spread);
    column("max_abs_drift", &AnalysisPoint::max_abs_drift);
    column("Re", &AnalysisPoint::Re);
    column("Ma", &AnalysisPoint::Ma);
    column("rho_dev", &AnalysisPoint::rho_dev);
    column("rho_dev_stderr", &AnalysisPoint::rho_dev_stderr);
    column("P_norm", &AnalysisPoint::P_norm);
    column("P_norm_stderr", &AnalysisPoint::P_norm_stderr);
    column("diss_dev", &AnalysisPoint::diss_dev);
    column("diss_dev_stderr", &AnalysisPoint::diss_dev_stderr);
    column("kin", &AnalysisPoint::kin);
    column("kin_stderr", &AnalysisPoint::kin_stderr);
    column("Re_over_I", &AnalysisPoint::Re_over_I);
    column("Re_over_I_stderr", &AnalysisPoint::Re_over_I_stderr);
    column("pot_ratio", &AnalysisPoint::pot_ratio);
    column("pot_ratio_stderr", &AnalysisPoint::pot_ratio_stderr);
    column("J", &AnalysisPoint::J);
    column("J_stderr", &AnalysisPoint::J_stderr);
    column("x19", &AnalysisPoint::x19);
    };
    write_points(f.create_group("points"), a.points);
    write_points(f.create_group("seed_points"), a.seed_points);
    {
      // Classes split over branches: one row per (class, branch), the branch's combined point.
      std::vector<AnalysisPoint> rows;
      std::vector<double> fraction;
      for (const BranchSplit& b : a.branches) {
        int total = 0;
        for (const AnalysisPoint& q : b.branches) total += q.seeds;
        for (const AnalysisPoint& q : b.branches) {
          rows.push_back(q);
          fraction.push_back(static_cast<double>(q.seeds) / total);
        }
      }
      const h5::Group bg = f.create_group("branches");
      write_points(bg, rows);
      bg.write_dataset("fraction", fraction, {rows.size()});
    }
    h5::Group fits = f.create_group("fits");
    // Why a law is absent (the analysis note), for `sphshear predict`.
    for (const ScalingLawFields& law : scaling_law_fields())
      if (!(fitted.*law.present)) fits.write_attribute("note_" + laws::info(law.law).key, (fitted.*law.fit).note);
    // Each fitted law: its parameters, the goodness of its fit and its covariance.
    for (const ScalingLawFields& law : scaling_law_fields()) {
      const FittedLaw f = fitted_law(a, law.law);
      if (!f.fit) continue;
      const laws::LawInfo& about = laws::info(law.law);
      h5::Group e = fits.create_group(about.key);
      const std::vector<std::string> names = laws::parameter_names(about);
      for (std::size_t j = 0; j < names.size(); ++j) write_param(e, names[j], *f.parameters[j]);
      write_fit_attrs(e, *f.fit, f.n_used);
      write_covariance(e, about.key.c_str(), fitted.*law.fit);
    }
    h5::Group t = fits.create_group("threshold");
    t.write_attribute("value", a.threshold.threshold);
    t.write_attribute("lower", a.threshold.lower);
    t.write_attribute("upper", a.threshold.upper);
    t.write_attribute("status", std::string(fit::to_string(a.threshold.status)));
    t.write_attribute("n_points", static_cast<std::int64_t>(a.threshold.n_used));
    // Every column of the analysis is a dimensionless number, a count or an index.
    h5::write_missing_units(f, [](const std::string&) { return std::string("1"); });
    for (const auto& [name, value] : provenance_attributes()) f.write_attribute(name, value);
    f.write_attribute("code_version", std::string(SPHSHEAR_VERSION_STRING));
    f.write_attribute("finished_utc", utc_now());
    f.flush();
  }
  rename_durably(h5_tmp, prefix + ".h5");
  {
    std::ostringstream csv;
    csv << "class_id,Re,Ma,rho_dev,rho_dev_stderr,P_norm,P_norm_stderr,diss_dev,diss_dev_stderr,kin,kin_stderr,"
           "Re_over_I,Re_over_I_stderr,pot_ratio,pot_ratio_stderr,J,J_stderr,x19,seeds,diss_spread,max_abs_drift\n";
    for (const AnalysisPoint& q : a.points)
      csv << fmt::format("{},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},"
                         "{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{},{:.17g},{:.17g}\n",
                         q.class_id, q.Re, q.Ma, q.rho_dev, q.rho_dev_stderr, q.P_norm, q.P_norm_stderr, q.diss_dev,
                         q.diss_dev_stderr, q.kin, q.kin_stderr, q.Re_over_I, q.Re_over_I_stderr, q.pot_ratio,
                         q.pot_ratio_stderr, q.J, q.J_stderr, q.x19, q.seeds, q.diss_spread, q.max_abs_drift);
    write_text_atomically(prefix + ".csv", csv.str());
  }
  write_text_atomically(prefix + ".md", format_analysis_report(a, source));
  write_text_atomically(prefix + ".laws.toml", scaling_laws_to_toml(fitted));
}

Json analysis_json(const Analysis& a, const std::string& source) {
  auto parameter = [](const fit::FitParameter& p) {
    return Json::object().set("value", p.value).set("stderr", p.stderr_).set("stderr_unscaled", p.stderr_unscaled);
  };
  auto goodness = [](Json law, const fit::FitResult& f, int n_used, int n_skipped) {
    law.set("chi2", f.chi2).set("dof", f.dof).set("reduced_chi2", f.reduced_chi2).set("p_value", f.p_value);
    law.set("n_points", n_used).set("n_skipped", n_skipped);
    return law;
  };
  Json by_law = Json::object();
  for (const laws::LawInfo& law : laws::all()) {
    const FittedLaw f = fitted_law(a, law.law);
    if (!f.fit) continue;
    Json entry = Json::object().set("law", laws::statement(law));
    const std::vector<std::string> names = laws::parameter_names(law);
    for (std::size_t j = 0; j < names.size(); ++j) entry.set(names[j], parameter(*f.parameters[j]));
    by_law.set(law.key, goodness(entry, *f.fit, f.n_used, f.n_skipped));
  }
  Json j = Json::object();
  j.set("schema", "sphshear-analysis-summary/1");
  j.set("source", source);
  j.set("branch", std::string(to_string(a.branch)));
  j.set("classes", static_cast<long long>(a.points.size()));
  j.set("seed_points", static_cast<long long>(a.seed_points.size()));
  j.set("classes_on_two_branches", static_cast<long long>(a.branches.size()));
  j.set("laws", by_law);
  j.set("dissipative_threshold", Json::object()
                                     .set("P_tot_over_Sigma_stiff", a.threshold.threshold)
                                     .set("lower", a.threshold.lower)
                                     .set("upper", a.threshold.upper)
                                     .set("status", std::string(fit::to_string(a.threshold.status))));
  j.set("notes", Json::array_of(a.notes));
  return j;
}

}  // namespace sph
