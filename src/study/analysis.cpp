#include "study/analysis.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>
#include <tuple>

#include <unistd.h>

#include <fmt/format.h>

#include "engine/averaging.hpp"
#include "io/config.hpp"
#include "io/file_safety.hpp"
#include "io/h5io.hpp"
#include "io/number_format.hpp"
#include "study/predict.hpp"
#include "io/provenance.hpp"
#include "sphshear_config.hpp"

namespace sph {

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
  attempt("Eq. 16", [&] { a.eq16 = fit::fit_eq16_pressure_density(rho, rho_e, p, p_e); });
  attempt("Eq. 17", [&] { a.eq17 = fit::fit_eq17_kinetic_stress(rei, rei_e, kin, kin_e); });
  attempt("Eq. 18", [&] { a.eq18 = fit::fit_eq18_potential_stress(J, J_e, pot, pot_e); });
  attempt("Eq. 19", [&] { a.eq19 = fit::fit_eq19_pressure(x19, p, p_e); });
  keep("Eq. 16", a.eq16);
  keep("Eq. 17", a.eq17);
  keep("Eq. 18", a.eq18);
  keep("Eq. 19", a.eq19);
  a.threshold = fit::dissipative_threshold(p, diss, diss_e);
  return a;
}

namespace {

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

std::string format_analysis_report(const Analysis& a, const std::string& source) {
  std::ostringstream out;
  out << "# Scaling laws of the implicit viscosities: fitted values\n\n";
  out << fmt::format("Source: `{}`, {} complete classes of equal (Re, Ma). Standard errors are scaled by "
                     "sqrt(chi2/dof) (docs/analysis.md).\n\n",
                     source, a.points.size());
  out << "| law | fitted | paper | goodness of fit |\n|---|---|---|---|\n";
  if (a.eq16)
    out << fmt::format("| Eq. 16, P_tot/Sigma_stiff = k (rho/rho0 - 1) | k = {} | k = 1 | {} ({} points) |\n",
                       pm(a.eq16->k), gof(a.eq16->fit), a.eq16->n_used);
  if (a.eq17)
    out << fmt::format("| Eq. 17, abs(S_kin)/Sigma_shear = a (Re/I)^b | a = {}, b = {} | b ~ 2 | {} ({} points) |\n",
                       pm(a.eq17->a), pm(a.eq17->b), gof(a.eq17->fit), a.eq17->n_used);
  if (a.eq18)
    out << fmt::format("| Eq. 18, S_pot/P_tot = mu_s + (1 - mu_s)/(I0/J + 1) | mu_s = {}, I0 = {} | constant below "
                       "J ~ 1e-3, rising above | {} ({} points) |\n",
                       pm(a.eq18->mu_s), pm(a.eq18->I0), gof(a.eq18->fit), a.eq18->n_used);
  if (a.eq19)
    out << fmt::format("| Eq. 19, P_tot/Sigma_stiff vs x = Ma/Re^(1/2) | beta_inert = {}, beta_int = {}, m_int = {}, "
                       "x_c = {} | m_int ~ 2/3, x_c ~ 3e-3 | {} ({} points) |\n",
                       pm(a.eq19->beta_inert), pm(a.eq19->beta_int), pm(a.eq19->m_int), pm(a.eq19->x_c),
                       gof(a.eq19->fit), a.eq19->n_used);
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
  const ScalingLaws laws = scaling_laws_from_analysis(a, laws_source);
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
    for (const auto& [law, info, present] : {std::make_tuple("eq16", &laws.eq16_fit, laws.has_eq16),
                                             std::make_tuple("eq17", &laws.eq17_fit, laws.has_eq17),
                                             std::make_tuple("eq18", &laws.eq18_fit, laws.has_eq18),
                                             std::make_tuple("eq19", &laws.eq19_fit, laws.has_eq19)})
      if (!present) fits.write_attribute(std::string("note_") + law, info->note);
    if (a.eq16) {
      h5::Group e = fits.create_group("eq16");
      write_param(e, "k", a.eq16->k);
      write_fit_attrs(e, a.eq16->fit, a.eq16->n_used);
      write_covariance(e, "eq16", laws.eq16_fit);
    }
    if (a.eq17) {
      h5::Group e = fits.create_group("eq17");
      write_param(e, "a", a.eq17->a);
      write_param(e, "b", a.eq17->b);
      write_fit_attrs(e, a.eq17->fit, a.eq17->n_used);
      write_covariance(e, "eq17", laws.eq17_fit);
    }
    if (a.eq18) {
      h5::Group e = fits.create_group("eq18");
      write_param(e, "mu_s", a.eq18->mu_s);
      write_param(e, "I0", a.eq18->I0);
      write_fit_attrs(e, a.eq18->fit, a.eq18->n_used);
      write_covariance(e, "eq18", laws.eq18_fit);
    }
    if (a.eq19) {
      h5::Group e = fits.create_group("eq19");
      write_param(e, "beta_inert", a.eq19->beta_inert);
      write_param(e, "beta_int", a.eq19->beta_int);
      write_param(e, "m_int", a.eq19->m_int);
      write_param(e, "x_c", a.eq19->x_c);
      write_fit_attrs(e, a.eq19->fit, a.eq19->n_used);
      write_covariance(e, "eq19", laws.eq19_fit);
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
  write_text_atomically(prefix + ".laws.toml", scaling_laws_to_toml(laws));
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
  Json laws = Json::object();
  if (a.eq16)
    laws.set("eq16", goodness(Json::object().set("law", "P_tot/Sigma_stiff = k (rho/rho0 - 1)")
                                  .set("k", parameter(a.eq16->k)),
                              a.eq16->fit, a.eq16->n_used, a.eq16->n_skipped));
  if (a.eq17)
    laws.set("eq17", goodness(Json::object().set("law", "|S_kin/Sigma_shear| = a (Re/I)^b")
                                  .set("a", parameter(a.eq17->a)).set("b", parameter(a.eq17->b)),
                              a.eq17->fit, a.eq17->n_used, a.eq17->n_skipped));
  if (a.eq18)
    laws.set("eq18", goodness(Json::object().set("law", "S_pot/P_tot = mu_s + (1 - mu_s)/(I0/J + 1), J = (Ma/I)^2")
                                  .set("mu_s", parameter(a.eq18->mu_s)).set("I0", parameter(a.eq18->I0)),
                              a.eq18->fit, a.eq18->n_used, a.eq18->n_skipped));
  if (a.eq19)
    laws.set("eq19", goodness(Json::object()
                                  .set("law", "P_tot/Sigma_stiff = ((beta_inert x^2)^-1 + (beta_int x^m_int)^-1)^-1, "
                                              "x = Ma/Re^(1/2)")
                                  .set("beta_inert", parameter(a.eq19->beta_inert))
                                  .set("beta_int", parameter(a.eq19->beta_int))
                                  .set("m_int", parameter(a.eq19->m_int))
                                  .set("x_c", parameter(a.eq19->x_c)),
                              a.eq19->fit, a.eq19->n_used, a.eq19->n_skipped));
  Json j = Json::object();
  j.set("schema", "sphshear-analysis-summary/1");
  j.set("source", source);
  j.set("branch", std::string(to_string(a.branch)));
  j.set("classes", static_cast<long long>(a.points.size()));
  j.set("seed_points", static_cast<long long>(a.seed_points.size()));
  j.set("classes_on_two_branches", static_cast<long long>(a.branches.size()));
  j.set("laws", laws);
  j.set("dissipative_threshold", Json::object()
                                     .set("P_tot_over_Sigma_stiff", a.threshold.threshold)
                                     .set("lower", a.threshold.lower)
                                     .set("upper", a.threshold.upper)
                                     .set("status", std::string(fit::to_string(a.threshold.status))));
  j.set("notes", Json::array_of(a.notes));
  return j;
}

}  // namespace sph
