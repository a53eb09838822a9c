// The sweep file (study/sweep_file.hpp): written from the plan and the jobs; and the run files of an earlier
// start checked for reuse.
#include "study/sweep_file.hpp"

#include <cmath>
#include <cstdint>
#include <filesystem>

#include <fmt/format.h>

#include "engine/averaging.hpp"
#include "io/h5io.hpp"
#include "io/provenance.hpp"
#include "io/run_file.hpp"
#include "io/text_util.hpp"
#include "sphshear_config.hpp"

namespace fs = std::filesystem;

namespace sph::sweep_detail {

namespace {

std::string read_input_toml(const std::string& path) {
  try {
    const h5::File f = h5::File::open(path);
    return f.read_attribute_string("input_toml");
  } catch (const std::exception&) {
    return std::string();
  }
}

}  // namespace

bool complete_and_matching(const Job& job) {
  if (!fs::exists(job.run_path)) return false;
  // In a child process: a damaged file of an earlier start must not hang or crash the sweep.
  if (!validate_run_file_isolated(job.run_path, true).empty()) return false;
  try {
    Config stored = parse_config(read_input_toml(job.run_path), job.run_path);
    stored.output.file = job.config.output.file;
    return to_toml(stored) == to_toml(job.config);
  } catch (const std::exception&) {
    return false;
  }
}

void write_sweep_file(const std::string& path, const SweepSpec& spec, const SweepPlan& plan,
                      const std::vector<Job>& jobs, const std::vector<std::pair<int, double>>& similarity) {
  const std::string tmp = path + ".tmp";
  {
    h5::File f = h5::File::create(tmp);
    f.write_attribute("schema", std::string("sphshear-sweep/1"));
    f.write_attribute("name", spec.name);
    f.write_attribute("code_version", std::string(SPHSHEAR_VERSION_STRING));
    f.write_attribute("updated_utc", utc_now());
    for (const auto& [name, value] : provenance_attributes()) f.write_attribute(name, value);
    f.write_attribute("kokkos_version", kokkos_version_string());
    f.write_attribute("tier", plan.tier);
    f.write_attribute("step_cap", plan.step_cap);
    f.write_attribute("grid_size", static_cast<std::int64_t>(plan.grid_size));
    f.write_attribute("max_re_system", spec.max_re_system);
    f.write_attribute("base_input_toml", to_toml(spec.base));
    f.write_attribute("status_codes", std::string("0 outside the tier, 1 pending, 2 complete, 3 failed"));

    // Per class: status, and the normalised results over its seeds (mean_over_seeds), with each seed's own.
    const std::size_t nc = plan.classes.size(), nm = plan.members.size();
    const std::size_t ns = static_cast<std::size_t>(plan.seeds);
    constexpr int nq = NormalisedResults::count;
    std::vector<std::int64_t> cstatus(nc, 0), crep(nc), cmembers(nc), csteps(nc), cid(nc), cseeds(nc, 0);
    std::vector<double> cre(nc), cma(nc), cdrift(nc, NAN);
    std::vector<std::vector<double>> cval(nq, std::vector<double>(nc, NAN)), cerr(nq, std::vector<double>(nc, NAN)),
        cspread(nq, std::vector<double>(nc, NAN));
    // Per seed: (class, seed index) row-major, nc x ns.
    std::vector<std::int64_t> sseed(nc * ns, -1), sstatus(nc * ns, 0), sarr(nc * ns, 0);
    std::vector<double> sdrift(nc * ns, NAN), slayer(nc * ns, NAN), sQ6(nc * ns, NAN);
    std::vector<std::vector<double>> sval(nq, std::vector<double>(nc * ns, NAN)),
        serr(nq, std::vector<double>(nc * ns, NAN));
    std::vector<std::vector<std::string>> crun(nc, std::vector<std::string>(ns));
    for (const SweepClass& c : plan.classes) {
      cid[c.id] = c.id;
      cre[c.id] = c.Re;
      cma[c.id] = c.Ma;
      csteps[c.id] = c.n_steps;
      crep[c.id] = plan.members[c.representative].index;
      cmembers[c.id] = static_cast<std::int64_t>(c.members.size());
    }
    // Status per class: 2 when every seed is complete, 3 when one failed, 1 while some are pending, 0 outside
    // the tier (and never run).
    std::vector<int> n_total(nc, 0), n_done(nc, 0), n_failed(nc, 0), n_outside(nc, 0);
    std::vector<std::vector<std::vector<Estimate>>> est(nq, std::vector<std::vector<Estimate>>(nc));
    for (const Job& j : jobs) {
      if (j.check) continue;
      const SweepMember& m = plan.members[j.member];
      const std::size_t c = static_cast<std::size_t>(m.class_id), q = c * ns + static_cast<std::size_t>(j.seed_index);
      ++n_total[c];
      sseed[q] = j.config.packing.seed;
      const bool done = j.status == 2 || j.status == 4;
      sstatus[q] = done ? 2 : (j.status == 3 ? 3 : (j.status == 5 ? 0 : 1));
      if (done) ++n_done[c];
      if (j.status == 3) ++n_failed[c];
      if (j.status == 5) ++n_outside[c];
      crun[c][static_cast<std::size_t>(j.seed_index)] =
          j.status == 5 ? std::string() : fs::path(j.run_path).lexically_relative(fs::path(path).parent_path()).string();
      if (!done) continue;
      const NormalisedResults n = normalise(j.results, derive(j.config), j.config);
      sdrift[q] = j.results.max_abs_drift;
      slayer[q] = j.results.layer_order;
      sQ6[q] = j.results.Q6_global;
      // Arrangement codes as in analysis.hpp: 0 unknown, 1 disordered, 2 layered.
      sarr[q] = j.results.arrangement == "layered" ? 2 : (j.results.arrangement == "disordered" ? 1 : 0);
      for (int k = 0; k < nq; ++k) {
        sval[k][q] = n.value[k];
        serr[k][q] = n.stderr_[k];
        Estimate e;
        e.value = n.value[k];
        e.stderr_ = n.stderr_[k];
        est[k][c].push_back(e);
      }
    }
    for (std::size_t c = 0; c < nc; ++c) {
      if (n_total[c] == 0) continue;
      cstatus[c] = n_done[c] == n_total[c] ? 2 : (n_failed[c] > 0 ? 3 : (n_outside[c] == n_total[c] ? 0 : 1));
      cseeds[c] = n_done[c];
      for (std::size_t k = 0; k < ns; ++k)
        if (!std::isnan(sdrift[c * ns + k]) && (std::isnan(cdrift[c]) || sdrift[c * ns + k] > cdrift[c]))
          cdrift[c] = sdrift[c * ns + k];
      if (cstatus[c] != 2) continue;
      for (int k = 0; k < nq; ++k) {
        const SeedMean sm = mean_over_seeds(est[k][c]);
        cval[k][c] = sm.mean.value;
        cerr[k][c] = sm.mean.stderr_;
        cspread[k][c] = sm.spread;
      }
    }
    h5::Group g = f.create_group("classes");
    g.write_attribute("seeds", static_cast<std::int64_t>(plan.seeds));
    g.write_dataset("id", cid, {nc});
    g.write_dataset("Re", cre, {nc});
    g.write_dataset("Ma", cma, {nc});
    g.write_dataset("n_steps", csteps, {nc});
    g.write_dataset("representative", crep, {nc});
    g.write_dataset("n_members", cmembers, {nc});
    g.write_dataset("status", cstatus, {nc});
    g.write_dataset("n_seeds", cseeds, {nc});
    g.write_dataset("max_abs_drift", cdrift, {nc});
    for (int k = 0; k < nq; ++k) {
      g.write_dataset(NormalisedResults::names[k], cval[k], {nc});
      g.write_dataset(std::string(NormalisedResults::names[k]) + "_stderr", cerr[k], {nc});
      g.write_dataset(std::string(NormalisedResults::names[k]) + "_spread", cspread[k], {nc});
    }
    for (std::size_t c = 0; c < nc; ++c) {
      g.write_attribute(fmt::format("run_file_{:03d}", c), crun[c][0]);
      for (std::size_t k = 0; k < ns; ++k) g.write_attribute(fmt::format("run_file_{:03d}_seed{:02d}", c, k), crun[c][k]);
    }
    h5::Group sg = g.create_group("seeds");
    sg.write_dataset("seed", sseed, {nc, ns});
    sg.write_dataset("status", sstatus, {nc, ns});
    sg.write_dataset("max_abs_drift", sdrift, {nc, ns});
    sg.write_dataset("layer_order", slayer, {nc, ns});
    sg.write_dataset("Q6_global", sQ6, {nc, ns});
    sg.write_dataset("arrangement", sarr, {nc, ns});
    for (int k = 0; k < nq; ++k) {
      sg.write_dataset(NormalisedResults::names[k], sval[k], {nc, ns});
      sg.write_dataset(std::string(NormalisedResults::names[k]) + "_stderr", serr[k], {nc, ns});
    }

    // Per member (one row per kept combination): inputs, numbers, status, and the normalised results of
    // its class (or of its own run, for a similarity check) with the dimensional values they imply.
    std::vector<std::int64_t> index(nm), mclass(nm), msteps(nm), mstatus(nm), own(nm, 0);
    std::vector<double> s(nm), rate(nm), eta(nm), B(nm), re(nm), ma(nm), res(nm);
    std::vector<std::vector<double>> mval(NormalisedResults::count, std::vector<double>(nm, NAN)),
        merr(NormalisedResults::count, std::vector<double>(nm, NAN));
    for (std::size_t k = 0; k < nm; ++k) {
      const SweepMember& m = plan.members[k];
      index[k] = m.index;
      s[k] = m.spacing;
      rate[k] = m.shear_rate;
      eta[k] = m.eta0;
      B[k] = m.B;
      re[k] = m.Re;
      ma[k] = m.Ma;
      res[k] = m.Re_system;
      mclass[k] = m.class_id;
      msteps[k] = m.n_steps;
      mstatus[k] = cstatus[m.class_id];
      for (int q = 0; q < NormalisedResults::count; ++q) {
        mval[q][k] = cval[q][m.class_id];
        merr[q][k] = cerr[q][m.class_id];
      }
    }
    for (const Job& j : jobs) {
      if (!j.check) {
        own[j.member] = 1;
        continue;
      }
      const std::size_t k = static_cast<std::size_t>(j.member);
      mstatus[k] = (j.status == 2 || j.status == 4) ? 2 : (j.status == 3 ? 3 : 1);
      own[k] = 1;
      if (mstatus[k] == 2) {
        const NormalisedResults n = normalise(j.results, derive(j.config), j.config);
        for (int q = 0; q < NormalisedResults::count; ++q) {
          mval[q][k] = n.value[q];
          merr[q][k] = n.stderr_[q];
        }
      }
    }
    h5::Group mg = f.create_group("members");
    for (const auto& [index, deviation] : similarity)
      mg.write_attribute(fmt::format("similarity_deviation_{:04d}", index), deviation);
    mg.write_dataset("index", index, {nm});
    mg.write_dataset("spacing", s, {nm});
    mg.write_dataset("shear_rate", rate, {nm});
    mg.write_dataset("eta0", eta, {nm});
    mg.write_dataset("B", B, {nm});
    mg.write_dataset("Re", re, {nm});
    mg.write_dataset("Ma", ma, {nm});
    mg.write_dataset("Re_system", res, {nm});
    mg.write_dataset("class_id", mclass, {nm});
    mg.write_dataset("n_steps", msteps, {nm});
    mg.write_dataset("status", mstatus, {nm});
    mg.write_dataset("own_run", own, {nm});
    for (int q = 0; q < NormalisedResults::count; ++q) {
      mg.write_dataset(NormalisedResults::names[q], mval[q], {nm});
      mg.write_dataset(std::string(NormalisedResults::names[q]) + "_stderr", merr[q], {nm});
    }
    for (const Job& j : jobs)
      if (j.status != 5 && j.seed_index == 0)
        mg.write_attribute(fmt::format("run_file_{:04d}", plan.members[j.member].index),
                         fs::path(j.run_path).lexically_relative(fs::path(path).parent_path()).string());
    // The members' inputs carry units; every other column is normalised, a count, an index or a status code.
    h5::write_missing_units(f, [](const std::string& name) {
      if (name == "spacing") return std::string("m");
      if (name == "shear_rate") return std::string("1/s");
      if (name == "eta0") return std::string("Pa s");
      if (name == "B") return std::string("Pa");
      return std::string("1");
    });
    f.flush();
  }
  fs::rename(tmp, path);
}

}  // namespace sph::sweep_detail
