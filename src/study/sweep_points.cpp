// The readers of a sweep file (sphshear-sweep/1): its classes and seeds as analysis points, and a one-line
// description. Host code without Kokkos, so that the HDF5 fuzz target (fuzz/fuzz_hdf5.cpp) can link it.
#include "study/analysis.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "engine/averaging.hpp"
#include "io/config.hpp"
#include "io/h5io.hpp"

namespace sph {

namespace {

std::vector<double> read(const h5::File& f, const std::string& name) { return f.open_dataset(name).read_doubles(); }

// Relative errors of a product or ratio, added in quadrature (the inputs' correlation is neglected).
double ratio_error(double value, double a, double ea, double b, double eb) {
  return std::fabs(value) * std::hypot(ea / a, eb / b);
}

}  // namespace

const char* to_string(Arrangement a) {
  switch (a) {
    case Arrangement::Disordered: return "disordered";
    case Arrangement::Layered: return "layered";
    default: return "unknown";
  }
}

Arrangement arrangement_from_string(const std::string& name) {
  for (Arrangement a : {Arrangement::Unknown, Arrangement::Disordered, Arrangement::Layered})
    if (name == to_string(a)) return a;
  throw std::invalid_argument(fmt::format("unknown arrangement '{}' (disordered, layered or unknown)", name));
}

namespace {

// The quantities of a point that are combined over seeds: (value, standard error) members.
const std::pair<double AnalysisPoint::*, double AnalysisPoint::*> combined_columns[] = {
    {&AnalysisPoint::rho_dev, &AnalysisPoint::rho_dev_stderr},
    {&AnalysisPoint::P_norm, &AnalysisPoint::P_norm_stderr},
    {&AnalysisPoint::diss_dev, &AnalysisPoint::diss_dev_stderr},
    {&AnalysisPoint::kin, &AnalysisPoint::kin_stderr},
    {&AnalysisPoint::Re_over_I, &AnalysisPoint::Re_over_I_stderr},
    {&AnalysisPoint::pot_ratio, &AnalysisPoint::pot_ratio_stderr},
    {&AnalysisPoint::J, &AnalysisPoint::J_stderr},
};

// A point from the normalised results of a run (or of a class), in the order of NormalisedResults::names:
// S_kin, S_pot, S_diss, S_tot over Sigma_shear, P_tot and P_eos over Sigma_stiff, rho/rho0, I.
AnalysisPoint point_from_normalised(int class_id, double re, double ma, const double* v, const double* e) {
  enum { kin = 0, pot = 1, diss = 2, ptot = 4, rho = 5, inert = 7 };
  AnalysisPoint q;
  q.class_id = class_id;
  q.Re = re;
  q.Ma = ma;
  q.rho_dev = v[rho] - 1.0;
  q.rho_dev_stderr = e[rho];
  q.P_norm = v[ptot];
  q.P_norm_stderr = e[ptot];
  q.diss_dev = v[diss] - 1.0;
  q.diss_dev_stderr = e[diss];
  q.kin = v[kin];
  q.kin_stderr = e[kin];
  q.Re_over_I = re / v[inert];  // NaN when I is (P_tot <= 0)
  q.Re_over_I_stderr = re * e[inert] / (v[inert] * v[inert]);
  // S_pot/P_tot = (S_pot/Sigma_shear) / (P_tot/Sigma_stiff) * Sigma_shear/Sigma_stiff, and
  // Sigma_shear/Sigma_stiff = Ma^2/Re.
  q.pot_ratio = v[pot] / v[ptot] * (ma * ma / re);
  q.pot_ratio_stderr = ratio_error(q.pot_ratio, v[pot], e[pot], v[ptot], e[ptot]);
  q.J = v[ptot];  // (Ma/I)^2 = P_tot/Sigma_stiff exactly
  q.J_stderr = e[ptot];
  q.x19 = ma / std::sqrt(re);
  return q;
}

}  // namespace

AnalysisPoint combine_seed_points(const std::vector<AnalysisPoint>& seeds) {
  if (seeds.empty()) throw std::invalid_argument("combine_seed_points: no seeds");
  AnalysisPoint q = seeds.front();
  q.seed = -1;
  q.seeds = static_cast<int>(seeds.size());
  for (const auto& [value, error] : combined_columns) {
    std::vector<Estimate> runs;
    for (const AnalysisPoint& p : seeds) {
      Estimate e;
      e.value = p.*value;
      e.stderr_ = p.*error;
      runs.push_back(e);
    }
    const SeedMean m = mean_over_seeds(runs);
    q.*value = m.mean.value;
    q.*error = m.mean.stderr_;
    if (value == &AnalysisPoint::diss_dev) q.diss_spread = m.spread;
  }
  q.max_abs_drift = NAN;
  for (const AnalysisPoint& p : seeds)
    if (!std::isnan(p.max_abs_drift) && (std::isnan(q.max_abs_drift) || p.max_abs_drift > q.max_abs_drift))
      q.max_abs_drift = p.max_abs_drift;
  q.arrangement = seeds.front().arrangement;
  for (const AnalysisPoint& p : seeds)
    if (p.arrangement != q.arrangement) q.arrangement = Arrangement::Unknown;
  return q;
}

SweepPoints load_sweep_points(const std::string& sweep_file, Arrangement branch) {
  const h5::File f = h5::File::open(sweep_file);
  if (!f.has_attribute("schema") || f.read_attribute_string("schema") != "sphshear-sweep/1")
    throw std::runtime_error(fmt::format("{} is not a sphshear sweep file (schema sphshear-sweep/1)", sweep_file));
  constexpr int nq = 8;  // NormalisedResults::count, in its order
  const char* const names[nq] = {"S_kin_over_Sigma_shear", "S_pot_over_Sigma_shear", "S_diss_over_Sigma_shear",
                                 "S_tot_over_Sigma_shear", "P_tot_over_Sigma_stiff", "rho_over_rho0",
                                 "P_eos_over_Sigma_stiff", "I"};
  const auto status = f.open_dataset("classes/status").read_int64s();
  const auto re = read(f, "classes/Re"), ma = read(f, "classes/Ma");
  const std::size_t nc = status.size();
  const bool per_seed = f.is_dataset("classes/seeds/status");
  // Per-seed arrays are nc x ns; a file without them has one "seed" per class: the class values.
  const std::string dir = per_seed ? "classes/seeds/" : "classes/";
  std::vector<std::vector<double>> val(nq), err(nq);
  for (int k = 0; k < nq; ++k) {
    val[k] = read(f, dir + names[k]);
    err[k] = read(f, dir + names[k] + "_stderr");
  }
  const std::size_t ns = nc > 0 ? val[0].size() / nc : 0;
  std::vector<std::int64_t> sstatus(nc * ns, 2), sseed(nc * ns, -1), sarr(nc * ns, 0);
  std::vector<double> sdrift(nc * ns, NAN);
  if (per_seed) {
    sstatus = f.open_dataset("classes/seeds/status").read_int64s();
    sseed = f.open_dataset("classes/seeds/seed").read_int64s();
    sdrift = read(f, "classes/seeds/max_abs_drift");
    if (f.is_dataset("classes/seeds/arrangement")) sarr = f.open_dataset("classes/seeds/arrangement").read_int64s();
  }
  SweepPoints out;
  for (std::size_t c = 0; c < nc; ++c) {
    if (status[c] != 2) continue;
    std::vector<AnalysisPoint> seeds;
    for (std::size_t k = 0; k < ns; ++k) {
      const std::size_t q = c * ns + k;
      if (sstatus[q] != 2) continue;
      double v[nq], e[nq];
      for (int i = 0; i < nq; ++i) {
        v[i] = val[i][q];
        e[i] = err[i][q];
      }
      AnalysisPoint p = point_from_normalised(static_cast<int>(c), re[c], ma[c], v, e);
      p.seed = sseed[q];
      p.max_abs_drift = sdrift[q];
      p.arrangement = static_cast<Arrangement>(sarr[q] >= 0 && sarr[q] <= 2 ? sarr[q] : 0);
      if (branch != Arrangement::Unknown && p.arrangement != branch) continue;
      seeds.push_back(p);
    }
    if (seeds.empty()) continue;
    out.classes.push_back(combine_seed_points(seeds));
    out.seeds.insert(out.seeds.end(), seeds.begin(), seeds.end());
  }
  return out;
}

std::vector<AnalysisPoint> load_analysis_points(const std::string& sweep_file) {
  return load_sweep_points(sweep_file).classes;
}

std::string describe_sweep(const std::string& sweep_file) {
  const h5::File f = h5::File::open(sweep_file);
  auto text = [&](const char* name) {
    return f.has_attribute(name) ? f.read_attribute_string(name) : std::string("?");
  };
  std::string classes;
  if (f.is_dataset("classes/status")) {
    const auto status = f.open_dataset("classes/status").read_int64s();
    classes = fmt::format(", {} of {} classes complete",
                          std::count(status.begin(), status.end(), std::int64_t{2}), status.size());
  }
  std::string base;
  if (f.has_attribute("base_input_toml")) {
    try {
      const Config c = parse_config(f.read_attribute_string("base_input_toml"), "base input of " + sweep_file);
      base = fmt::format(", h/s = {:g}, xi = {:g}, n_per_side = {}, perturbation = {:g}", c.particles.h_over_s,
                         c.fluid.xi, c.particles.n_per_side, c.packing.perturbation);
    } catch (const std::exception&) {
      base = ", base input unreadable";
    }
  }
  std::string seeds;
  if (f.is_dataset("classes/seeds/seed")) {
    const h5::Shape shape = f.open_dataset("classes/seeds/seed").shape();
    if (shape.size() == 2) seeds = fmt::format(", {} seeds per class", shape[1]);
  }
  return fmt::format("sweep '{}', tier '{}'{}{}{}; sweep file updated {} by sphshear {} at commit {}", text("name"),
                     text("tier"), classes, seeds, base, text("updated_utc"), text("code_version"),
                     f.has_attribute("git_commit") ? f.read_attribute_string("git_commit") : "not recorded");
}

}  // namespace sph
