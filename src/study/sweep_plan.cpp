// The plan of a sweep (study/sweep_plan.hpp): the grid, its classes of equal (Re, Ma), the tier's selection,
// the plan as a table, and the normalised results that make the classes' members alike.
#include "study/sweep_plan.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include <fmt/format.h>

#include "io/text_util.hpp"

namespace sph {

const char* const NormalisedResults::names[NormalisedResults::count] = {
    "S_kin_over_Sigma_shear", "S_pot_over_Sigma_shear", "S_diss_over_Sigma_shear", "S_tot_over_Sigma_shear",
    "P_tot_over_Sigma_stiff", "rho_over_rho0",          "P_eos_over_Sigma_stiff",  "I"};

NormalisedResults normalise(const Results& r, const Derived& d, const Config& c) {
  NormalisedResults n{};
  const Estimate* e[NormalisedResults::count] = {&r.S_kin, &r.S_pot, &r.S_diss, &r.S_tot,
                                                 &r.P_tot, &r.density_mean, &r.pressure_eos_mean, &r.I};
  const double scale[NormalisedResults::count] = {d.Sigma_shear, d.Sigma_shear, d.Sigma_shear, d.Sigma_shear,
                                                  d.Sigma_stiff, c.fluid.rho0,  d.Sigma_stiff, 1.0};
  for (int k = 0; k < NormalisedResults::count; ++k) {
    n.value[k] = e[k]->value / scale[k];
    n.stderr_[k] = e[k]->stderr_ / scale[k];
  }
  return n;
}

// ---------------------------------------------------------------------------------------------------
// Plan

SweepPlan plan_sweep(const SweepSpec& spec, const std::string& tier_name, int seeds) {
  SweepPlan plan;
  plan.seeds = seeds > 0 ? seeds : static_cast<int>(spec.seeds);
  if (plan.seeds < 1 || plan.seeds > 100)
    throw ConfigError(fmt::format("seeds = {} is out of range (allowed: 1..100)", plan.seeds));
  plan.tier = tier_name.empty() ? spec.default_tier : tier_name;
  const auto tier = spec.tiers.find(plan.tier);
  if (tier == spec.tiers.end()) {
    std::string list;
    for (const auto& t : spec.tiers) list += (list.empty() ? "" : ", ") + t.first;
    throw ConfigError(fmt::format("unknown tier '{}' (tiers of this sweep: {})", plan.tier, list));
  }
  plan.step_cap = tier->second;
  const std::size_t ns = spec.spacing.size(), ng = spec.shear_rate.size(), ne = spec.eta0.size(), nb = spec.B.size();
  plan.grid_size = static_cast<int>(ns * ng * ne * nb);
  for (std::size_t is = 0; is < ns; ++is)
    for (std::size_t ig = 0; ig < ng; ++ig)
      for (std::size_t ie = 0; ie < ne; ++ie)
        for (std::size_t ib = 0; ib < nb; ++ib) {
          SweepMember m;
          m.index = static_cast<int>(((is * ng + ig) * ne + ie) * nb + ib);
          m.spacing = spec.spacing[is];
          m.shear_rate = spec.shear_rate[ig];
          m.eta0 = spec.eta0[ie];
          m.B = spec.B[ib];
          m.config = spec.base;
          m.config.particles.spacing = m.spacing;
          m.config.shear.shear_rate = m.shear_rate;
          m.config.fluid.eta0 = m.eta0;
          m.config.fluid.B = m.B;
          // Only the combinations kept by max_re_system are members, and only they must be valid cases.
          const Derived d = derive(m.config);
          m.Re = d.Re;
          m.Ma = d.Ma;
          m.Re_system = d.Re_system;
          m.n_steps = d.n_steps;
          if (!(m.Re_system <= spec.max_re_system * (1.0 + 1e-12))) continue;
          validate(m.config);
          plan.members.push_back(m);
        }
  // Classes of equal (Re, Ma), to 1e-9 relative.
  auto same = [](double a, double b) { return std::fabs(a - b) <= 1e-9 * std::max(std::fabs(a), std::fabs(b)); };
  for (std::size_t k = 0; k < plan.members.size(); ++k) {
    SweepMember& m = plan.members[k];
    for (SweepClass& c : plan.classes)
      if (same(c.Re, m.Re) && same(c.Ma, m.Ma)) {
        m.class_id = c.id;
        c.members.push_back(static_cast<int>(k));
        break;
      }
    if (m.class_id < 0) {
      SweepClass c;
      c.id = static_cast<int>(plan.classes.size());
      c.Re = m.Re;
      c.Ma = m.Ma;
      c.n_steps = m.n_steps;
      c.members.push_back(static_cast<int>(k));
      c.representative = static_cast<int>(k);
      m.class_id = c.id;
      plan.classes.push_back(c);
    }
  }
  // Order classes by cost (then Re, Ma) and renumber.
  std::vector<SweepClass> ordered = plan.classes;
  std::stable_sort(ordered.begin(), ordered.end(), [](const SweepClass& a, const SweepClass& b) {
    if (a.n_steps != b.n_steps) return a.n_steps < b.n_steps;
    if (a.Re != b.Re) return a.Re < b.Re;
    return a.Ma < b.Ma;
  });
  for (std::size_t id = 0; id < ordered.size(); ++id) {
    ordered[id].id = static_cast<int>(id);
    for (int k : ordered[id].members) plan.members[k].class_id = static_cast<int>(id);
  }
  plan.classes = ordered;
  for (const SweepClass& c : plan.classes) {
    if (plan.step_cap > 0 && c.n_steps > plan.step_cap) continue;
    plan.selected.push_back(c.id);
    for (std::size_t k = 1; k < c.members.size() && static_cast<std::int64_t>(k) <= spec.similarity_checks; ++k)
      plan.checks.push_back(c.members[k]);
  }
  return plan;
}

std::string format_plan(const SweepPlan& plan, double seconds_per_step, int jobs) {
  std::ostringstream out;
  std::int64_t steps = 0, longest = 0;
  for (int id : plan.selected) {
    steps += plan.seeds * plan.classes[id].n_steps;
    longest = std::max(longest, plan.classes[id].n_steps);
  }
  for (int k : plan.checks) steps += plan.members[k].n_steps;
  out << fmt::format("sweep plan: {} combinations, {} kept (Re_system limit), {} classes of equal (Re, Ma)\n",
                     plan.grid_size, plan.members.size(), plan.classes.size());
  out << fmt::format("tier '{}' (step cap {}): {} classes x {} seed{}, {} similarity checks, {} steps in all\n",
                     plan.tier, plan.step_cap > 0 ? fmt::format("{}", plan.step_cap) : std::string("none"),
                     plan.selected.size(), plan.seeds, plan.seeds == 1 ? "" : "s", plan.checks.size(), steps);
  out << fmt::format("  {:>5} {:>12} {:>12} {:>12} {:>7} {:>9}\n", "class", "Re", "Ma", "n_steps", "members", "in tier");
  for (const SweepClass& c : plan.classes) {
    const bool in = std::find(plan.selected.begin(), plan.selected.end(), c.id) != plan.selected.end();
    out << fmt::format("  {:>5} {:>12.4g} {:>12.4g} {:>12} {:>7} {:>9}\n", c.id, c.Re, c.Ma, c.n_steps,
                       c.members.size(), in ? "yes" : "-");
  }
  const double serial = steps * seconds_per_step;
  const double wall = std::max(serial / std::max(1, jobs), longest * seconds_per_step);
  out << fmt::format("estimated time: {} with {} run{} at once ({:.0f} steps/s per run measured here)\n",
                     format_duration(wall), jobs, jobs == 1 ? "" : "s",
                     seconds_per_step > 0 ? 1.0 / seconds_per_step : 0.0);
  return out.str();
}

}  // namespace sph
