#include "study/sweep.hpp"

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <sstream>
#include <thread>

#include <fcntl.h>
#include <poll.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fmt/format.h>

#include "engine/averaging.hpp"
#include "io/file_safety.hpp"
#include "io/h5io.hpp"
#include "engine/openmp_wait.hpp"
#include "io/provenance.hpp"
#include "io/run_file.hpp"
#include "engine/simulation.hpp"
#include "io/text_util.hpp"
#include "sphshear_config.hpp"

namespace fs = std::filesystem;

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

// ---------------------------------------------------------------------------------------------------
// Execution

namespace {

volatile std::sig_atomic_t g_sweep_signal = 0;
extern "C" void on_sweep_signal(int sig) { g_sweep_signal = sig; }

struct Job {
  int member = 0;          // index into plan.members
  bool check = false;      // a similarity check (not the class representative)
  int seed_index = 0;      // 0 .. plan.seeds - 1: packing.seed = base seed + seed_index
  std::string toml_path, run_path;
  Config config;
  std::int64_t steps_done = 0;  // while running
  int status = 0;          // 0 pending, 1 running, 2 complete, 3 failed, 4 reused
  std::string message;
  Results results;
};

std::string read_input_toml(const std::string& path) {
  try {
    const h5::File f = h5::File::open(path);
    return f.read_attribute_string("input_toml");
  } catch (const std::exception&) {
    return std::string();
  }
}

// A run file is reused when it is complete and was made from the same input. The output file name is left
// out of the comparison (it holds the output directory as typed, which may differ between starts).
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

// A child process of the sphshear binary: `run` of one member (process engine) or `ensemble` of several.
struct Child {
  std::vector<std::size_t> jobs;  // indices into the sweep's jobs; member k of an ensemble is jobs[k]
  pid_t pid = -1;
  int err_fd = -1;
  std::string err_buffer, last_lines;
  bool running = false;
};

}  // namespace

std::vector<std::string> child_environment() {
  // The children's threads are unpinned (OMP_PROC_BIND=false), since several runs may share the cores. And
  // unless the user chose how OpenMP threads wait, a waiting thread spins 1000 times before it sleeps, not
  // libgomp's 300 000 (openmp_wait.hpp). The sphshear program already runs so, and its children inherit it;
  // this is for other programs that call run_sweep. With the default, the smoke tier of the paper's sweep took
  // 352 s beside one busy process, against 70 s with 1000 spins, and about 30 s alone either way.
  std::vector<std::string> env;
  for (char** e = environ; *e != nullptr; ++e)
    if (std::strncmp(*e, "OMP_PROC_BIND=", 14) != 0) env.emplace_back(*e);
  env.emplace_back("OMP_PROC_BIND=false");
  if (short_spin_waits_apply()) env.emplace_back(fmt::format("GOMP_SPINCOUNT={}", kShortSpinCount));
  return env;
}

namespace {

void start_child(Child& child, std::vector<Job>& jobs, const std::string& exe, int threads,
                 const std::vector<std::string>& extra) {
  std::vector<std::string> args = {exe, child.jobs.size() == 1 ? "run" : "ensemble"};
  for (std::size_t j : child.jobs) args.push_back(jobs[j].toml_path);
  // --resume: a run interrupted in an earlier start continues from its checkpoint (or starts, without one);
  // --overwrite: one that cannot (another input, a damaged file) replaces the file (the sweep's own).
  for (const char* a : {"--allow-long", "--resume", "--overwrite", "--progress", "lines"}) args.emplace_back(a);
  args.push_back(fmt::format("--kokkos-threads={}", threads));
  args.insert(args.end(), extra.begin(), extra.end());
  // Everything the child needs is built before fork(): after it, the child only calls what is safe in a copy
  // of a threaded process (dup2, open, close, execve, write).
  std::vector<std::string> env = child_environment();
  std::vector<char*> argv, envp;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  for (std::string& e : env) envp.push_back(e.data());
  envp.push_back(nullptr);
  const std::string exec_failed = fmt::format("sphshear sweep: cannot execute {}: ", exe);
  int fds[2];
  if (pipe2(fds, O_CLOEXEC) != 0) throw std::runtime_error(fmt::format("pipe failed: {}", std::strerror(errno)));
  const pid_t parent = getpid();
  const pid_t pid = fork();
  if (pid < 0) throw std::runtime_error(fmt::format("fork failed: {}", std::strerror(errno)));
  if (pid == 0) {
    // If the sweep dies, however it dies (SIGKILL too), the kernel sends the child SIGTERM: it stops as on
    // SIGTERM, with its run file kept. A parent already gone before this line: stop at once.
    prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (getppid() != parent) _exit(130);
    // Child: stderr into the pipe, stdout (the results tables) discarded.
    dup2(fds[1], STDERR_FILENO);
    close(fds[0]);
    close(fds[1]);
    const int devnull = open("/dev/null", O_WRONLY);
    if (devnull >= 0) dup2(devnull, STDOUT_FILENO);
    execve(exe.c_str(), argv.data(), envp.data());
    const char* why = std::strerror(errno);
    [[maybe_unused]] ssize_t w = write(STDERR_FILENO, exec_failed.data(), exec_failed.size());
    w = write(STDERR_FILENO, why, std::strlen(why));
    w = write(STDERR_FILENO, "\n", 1);
    _exit(127);
  }
  close(fds[1]);
  fcntl(fds[0], F_SETFL, fcntl(fds[0], F_GETFL) | O_NONBLOCK);
  child.pid = pid;
  child.err_fd = fds[0];
  child.running = true;
  for (std::size_t j : child.jobs) jobs[j].status = 1;
}

// Reads what a child wrote to stderr: progress (steps done), members of an ensemble that finished (returned,
// as indices into child.jobs), and the last lines for messages.
std::vector<int> drain(Child& child, std::vector<Job>& jobs) {
  std::vector<int> finished;
  char buf[4096];
  for (;;) {
    const ssize_t n = read(child.err_fd, buf, sizeof buf);
    if (n <= 0) break;
    child.err_buffer.append(buf, static_cast<std::size_t>(n));
  }
  std::size_t pos;
  while ((pos = child.err_buffer.find('\n')) != std::string::npos) {
    const std::string line = child.err_buffer.substr(0, pos);
    child.err_buffer.erase(0, pos + 1);
    long long k = 0, total = 0;
    int member = 0;
    if (std::sscanf(line.c_str(), "[sphshear] step %lld/%lld", &k, &total) == 2 && child.jobs.size() == 1)
      jobs[child.jobs[0]].steps_done = k;
    if (std::sscanf(line.c_str(), "[sphshear] ensemble steps %lld/%lld", &k, &total) == 2 && child.jobs.size() > 1) {
      // Shared out over the members still running, for the sweep's step count.
      std::vector<std::size_t> live;
      for (std::size_t j : child.jobs)
        if (jobs[j].status == 1) live.push_back(j);
      std::int64_t rest = k;
      for (std::size_t j : child.jobs)
        if (jobs[j].status != 1) rest -= jobs[j].config.shear.shear_rate > 0 ? derive(jobs[j].config).n_steps : 0;
      for (std::size_t j : live) jobs[j].steps_done = live.empty() ? 0 : std::max<std::int64_t>(0, rest) / live.size();
    }
    // sscanf counts %d as matched even when the text after it differs: %n marks a full match.
    int end = 0;
    if (std::sscanf(line.c_str(), "[sphshear] member %d complete%n", &member, &end) == 1 && end > 0 && member >= 0 &&
        member < static_cast<int>(child.jobs.size()))
      finished.push_back(member);
    end = 0;
    if (std::sscanf(line.c_str(), "[sphshear] member %d failed%n", &member, &end) == 1 && end > 0 && member >= 0 &&
        member < static_cast<int>(child.jobs.size()))
      jobs[child.jobs[member]].message = line;
    if (line.find("WARNING") == std::string::npos && line.find("OMP_P") == std::string::npos &&
        line.find("For ") == std::string::npos && line.find("In general") == std::string::npos)
      child.last_lines = line;
  }
  return finished;
}

// The sweep file, written whole to a temporary file and renamed over the old one, so it is never half
// written (docs/sweep.md has the layout).
void write_sweep_file(const std::string& path, const SweepSpec& spec, const SweepPlan& plan,
                      const std::vector<Job>& jobs,
                      const std::vector<std::pair<int, double>>& similarity = {}) {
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

// A word for a POSIX shell: as it is when it holds only characters no shell treats specially, else in single
// quotes (a quote inside as '\'').
std::string shell_quote(const std::string& word) {
  if (!word.empty() && word.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789"
                                              "_-+./:=@%,") == std::string::npos)
    return word;
  std::string out = "'";
  for (char c : word) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

// Seconds per step of one run of the base case on one thread, timed here (for the plan's estimate).
double calibrate_seconds_per_step(const Config& base) {
  Simulation<Kokkos::Serial> sim(base);
  sim.set_streaming_velocity();
  sim.prepare();
  const auto t0 = std::chrono::steady_clock::now();
  int steps = 0;
  while (steps < 10 || std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() < 0.3) {
    sim.step();
    ++steps;
  }
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / steps;
}

}  // namespace

SweepOutcome run_sweep(const SweepSpec& spec, const SweepOptions& options) {
  std::ostream& log = options.log ? *options.log : std::cerr;
  const auto t_start = std::chrono::steady_clock::now();
  const SweepPlan plan = plan_sweep(spec, options.tier, options.seeds);
  // Ranks of an MPI start (sweep_comm.hpp): rank 0 owns the sweep file; every rank runs its share.
  const SweepComm alone;
  const SweepComm& comm = options.comm ? *options.comm : alone;
  const bool root = comm.root();
  // The cores of this rank: the node's, shared among the node's ranks.
  const int cores =
      std::max(1, static_cast<int>(std::max(1u, std::thread::hardware_concurrency())) / comm.local_size());
  const bool ensemble = options.engine != "processes";
  // Threads of each child: --threads-per-run when given; otherwise all cores for the ensemble's one child, one
  // for each process of the process engine.
  const int threads = options.threads_per_run > 0 ? options.threads_per_run : (ensemble ? cores : 1);
  const int jobs_at_once = options.jobs > 0 ? options.jobs : std::max(1, cores / threads);
  if (root) {
    const double sps = calibrate_seconds_per_step(spec.base);
    // The estimate counts the ensemble's threads as that many runs at once at the speed of one run on one
    // thread, and the ranks as that many such engines.
    log << format_plan(plan, sps, (ensemble ? threads : jobs_at_once) * comm.size());
    if (comm.size() > 1)
      log << fmt::format("[sweep] {} ranks ({} on this node), {} cores and {} thread{} per run on each\n", comm.size(),
                         comm.local_size(), cores, threads, threads == 1 ? "" : "s");
  }
  SweepOutcome outcome;
  outcome.sweep_file = (fs::path(spec.output_dir) / "sweep.h5").string();
  if (options.dry_run) return outcome;
  // One sweep per output directory: a second one fails here, before it touches a file (file_safety.hpp).
  std::unique_ptr<OutputLock> lock;
  std::int64_t lock_failed = 0;
  std::string lock_error;
  if (root) {
    try {
      fs::create_directories(fs::path(spec.output_dir) / "runs");
      lock = std::make_unique<OutputLock>(outcome.sweep_file, "the sweep file");
    } catch (const std::exception& e) {
      lock_failed = 1;
      lock_error = e.what();
    }
  }
  if (comm.max(lock_failed) != 0) {
    if (root) throw RunError(fmt::format("{} (output_dir = '{}')", lock_error, spec.output_dir), 5);
    throw RunError("sweep: rank 0 could not take the output directory (its message says why)", 5);
  }
  if (options.executable.empty() || !fs::exists(options.executable))
    throw std::runtime_error(fmt::format("sweep: the sphshear executable '{}' does not exist", options.executable));

  std::vector<Job> jobs;
  // One run per (class, seed): the class representative with packing.seed = base seed + seed index, in
  // member-NNNN-seedS.h5 (S the packing seed); similarity checks with the base seed.
  auto add_job = [&](int member, bool check, int seed_index) {
    Job j;
    j.member = member;
    j.check = check;
    j.seed_index = seed_index;
    j.config = plan.members[member].config;
    j.config.packing.seed = spec.base.packing.seed + seed_index;
    const std::string stem =
        fmt::format("member-{:04d}-seed{}", plan.members[member].index, j.config.packing.seed);
    j.toml_path = (fs::path(spec.output_dir) / "runs" / (stem + ".toml")).string();
    j.run_path = (fs::path(spec.output_dir) / "runs" / (stem + ".h5")).string();
    j.config.output.file = j.run_path;
    j.config.run.allow_long = true;
    jobs.push_back(j);
  };
  for (int id : plan.selected)
    for (int k = 0; k < plan.seeds; ++k) add_job(plan.classes[id].representative, false, k);
  for (int k : plan.checks) add_job(k, true, 0);
  outcome.runs_total = static_cast<int>(jobs.size());
  // Classes outside the tier whose runs are complete from an earlier sweep keep their results in the
  // sweep file (status 5 marks the others: outside the tier, never run).
  for (const SweepClass& c : plan.classes) {
    if (std::find(plan.selected.begin(), plan.selected.end(), c.id) != plan.selected.end()) continue;
    for (int k = 0; k < plan.seeds; ++k) {
      add_job(c.representative, false, k);
      Job& j = jobs.back();
      if (root && complete_and_matching(j)) {
        j.results = read_results(j.run_path);
        j.status = 4;
      } else {
        j.status = 5;
      }
    }
  }

  // Resume: a complete run file made from the same input is kept (rank 0 decides, and tells the others).
  std::int64_t steps_total = 0, steps_reused = 0;
  std::vector<bool> in_tier(jobs.size());
  for (std::size_t j = 0; j < jobs.size(); ++j) in_tier[j] = jobs[j].status == 0;
  for (Job& j : jobs) {
    if (j.status == 4 || j.status == 5) continue;  // outside the tier
    const std::int64_t n = plan.members[j.member].n_steps;
    steps_total += n;
    if (root && complete_and_matching(j)) {
      j.results = read_results(j.run_path);
      j.status = 4;
    } else if (root) {
      std::ofstream(j.toml_path) << to_toml(j.config);
    }
  }
  {
    std::vector<std::int64_t> status(jobs.size());
    for (std::size_t j = 0; j < jobs.size(); ++j) status[j] = jobs[j].status;
    comm.broadcast(status);
    for (std::size_t j = 0; j < jobs.size(); ++j) {
      if (!root) jobs[j].status = static_cast<int>(status[j]);
      if (in_tier[j] && jobs[j].status == 4) {
        steps_reused += plan.members[jobs[j].member].n_steps;
        ++outcome.runs_reused;
      }
    }
  }
  if (root && outcome.runs_reused > 0)
    log << fmt::format("[sweep] resuming: {} of {} runs are complete and kept\n", outcome.runs_reused, outcome.runs_total);
  if (root) write_sweep_file(outcome.sweep_file, spec, plan, jobs);

  // Job arrays: one self-contained command per pending run, for a scheduler to run; a later `sphshear sweep`
  // keeps the runs they completed.
  if (options.list_jobs) {
    if (!root) return outcome;
    int listed = 0;
    for (const Job& j : jobs) {
      if (j.status != 0) continue;
      std::string cmd = shell_quote(options.executable) + " run " + shell_quote(fs::absolute(j.toml_path).string()) +
                        " --allow-long --resume --overwrite --progress lines";
      if (options.threads_per_run > 0) cmd += fmt::format(" --kokkos-threads={}", options.threads_per_run);
      std::cout << cmd << '\n';
      ++listed;
    }
    std::cout << std::flush;
    log << fmt::format("[sweep] {} command{} for the pending runs written to stdout ({} of {} runs complete); once "
                       "they have run, `sphshear sweep` with the same file and tier collects their results\n",
                       listed, listed == 1 ? "" : "s", outcome.runs_reused, outcome.runs_total);
    return outcome;
  }

  // The pending runs shared out over the ranks. Rank 0 keeps the others' runs as running (status 1) until
  // their rank says they ended; another rank marks those not its own with status 6.
  std::vector<std::size_t> pending;
  for (std::size_t j = 0; j < jobs.size(); ++j)
    if (jobs[j].status == 0) pending.push_back(j);
  if (comm.size() > 1) {
    std::vector<std::int64_t> cost;
    for (std::size_t j : pending) cost.push_back(plan.members[jobs[j].member].n_steps);
    const std::vector<int> owner = share_out(cost, comm.size());
    int mine = 0;
    for (std::size_t p = 0; p < pending.size(); ++p) {
      if (owner[p] == comm.rank()) {
        ++mine;
        continue;
      }
      jobs[pending[p]].status = root ? 1 : 6;
    }
    if (root)
      log << fmt::format("[sweep] {} pending runs over {} ranks ({} on rank 0)\n", pending.size(), comm.size(), mine);
  }
  // On a GPU build, each rank's children use the device of its local rank (modulo the node's devices).
  std::vector<std::string> child_args;
  if (comm.size() > 1 && !Kokkos::SpaceAccessibility<Kokkos::DefaultExecutionSpace, Kokkos::HostSpace>::accessible) {
#if KOKKOS_VERSION >= 40300
    const int devices = std::max(1, Kokkos::num_devices());
    child_args.push_back(fmt::format("--kokkos-device-id={}", comm.local_rank() % devices));
#else
    child_args.push_back(fmt::format("--kokkos-device-id={}", comm.local_rank()));
#endif
  }

  // Children: the ensemble engine runs the pending members of each compatible group (same n_per_side,
  // h_over_s, neighbour skin and pair list) as one `sphshear ensemble` process (all cores, or --threads-per-run); the process engine runs
  // one `sphshear run` per member, several at once.
  std::vector<Child> children;
  if (ensemble) {
    for (std::size_t j = 0; j < jobs.size(); ++j) {
      if (jobs[j].status != 0) continue;
      const Config& c = jobs[j].config;
      Child* group = nullptr;
      for (Child& ch : children) {
        const Config& o = jobs[ch.jobs[0]].config;
        if (o.particles.n_per_side == c.particles.n_per_side && o.particles.h_over_s == c.particles.h_over_s &&
            effective_neighbor_skin(o) == effective_neighbor_skin(c) && o.run.pair_list == c.run.pair_list)
          group = &ch;
      }
      if (!group) {
        children.emplace_back();
        group = &children.back();
      }
      group->jobs.push_back(j);
    }
  } else {
    for (std::size_t j = 0; j < jobs.size(); ++j)
      if (jobs[j].status == 0) {
        children.emplace_back();
        children.back().jobs.push_back(j);
      }
  }
  const int children_at_once = ensemble ? 1 : jobs_at_once;


  g_sweep_signal = 0;
  auto old_int = std::signal(SIGINT, on_sweep_signal);
  auto old_term = std::signal(SIGTERM, on_sweep_signal);
  const bool live = options.progress == ProgressMode::Auto && isatty(STDERR_FILENO) && &log == &std::cerr;
  const auto t0 = std::chrono::steady_clock::now();
  auto last_report = t0 - std::chrono::hours(1);
  std::size_t next = 0;
  int running = 0;
  std::int64_t steps_finished = 0;
  bool stopping = false;
  // A run that ended here (or, on rank 0, on another rank): its results are read from its file; rank 0 writes
  // the sweep file, another rank tells rank 0.
  auto finish_job = [&](Job& j, bool exited_ok, const std::string& why) {
    if (j.status != 1) return;
    if (exited_ok && validate_run_file(j.run_path, true).empty()) {
      j.results = read_results(j.run_path);
      j.status = 2;
      ++outcome.runs_done;
      steps_finished += plan.members[j.member].n_steps;
    } else {
      j.status = 3;
      if (j.message.empty()) j.message = why;
      ++outcome.runs_failed;
      log << fmt::format("\n[sweep{}] run of member {} (class {}, seed {}) failed: {}\n",
                         root ? std::string() : fmt::format(" rank {}", comm.rank()), plan.members[j.member].index,
                         plan.members[j.member].class_id, j.config.packing.seed, j.message);
    }
    j.steps_done = 0;
    if (root) {
      write_sweep_file(outcome.sweep_file, spec, plan, jobs);
    } else {
      SweepMessage m;
      m.kind = SweepMessage::Ended;
      m.job = static_cast<std::int64_t>(&j - jobs.data());
      m.status = j.status;
      m.text = j.message;
      comm.send(m);
    }
  };
  int ranks_finished = 0;  // on rank 0: the other ranks whose share has ended
  bool sent_finished = false;
  std::vector<std::int64_t> remote_in_flight(static_cast<std::size_t>(comm.size()), 0);
  auto last_progress_sent = t0;
  for (;;) {
    if (g_sweep_signal != 0 && !stopping) {
      stopping = true;
      for (Child& c : children)
        if (c.running) kill(c.pid, SIGTERM);
    }
    while (!stopping && running < children_at_once && next < children.size()) {
      start_child(children[next++], jobs, options.executable, threads, child_args);
      ++running;
    }
    SweepMessage m;
    while (comm.receive(m)) {
      if (m.kind == SweepMessage::Finished) {
        ++ranks_finished;
        remote_in_flight[static_cast<std::size_t>(m.from)] = 0;
      } else if (m.kind == SweepMessage::Progress) {
        remote_in_flight[static_cast<std::size_t>(m.from)] = m.steps;
      } else if (m.job >= 0 && m.job < static_cast<std::int64_t>(jobs.size())) {
        Job& j = jobs[static_cast<std::size_t>(m.job)];
        j.message = m.text;
        finish_job(j, m.status == 2, m.text);
      }
    }
    if (running == 0) {
      if (!root) {
        if (!sent_finished) {
          SweepMessage done;
          done.kind = SweepMessage::Finished;
          comm.send(done);
          sent_finished = true;
        }
        break;
      }
      if (ranks_finished >= comm.size() - 1) break;
    }
    std::vector<pollfd> fds;
    for (const Child& c : children)
      if (c.running) fds.push_back(pollfd{c.err_fd, POLLIN, 0});
    poll(fds.data(), fds.size(), comm.size() > 1 ? 200 : 500);
    for (Child& c : children) {
      if (!c.running) continue;
      for (int k : drain(c, jobs)) finish_job(jobs[c.jobs[k]], true, "");
      int wstatus = 0;
      const pid_t r = waitpid(c.pid, &wstatus, WNOHANG);
      if (r != c.pid) continue;
      for (int k : drain(c, jobs)) finish_job(jobs[c.jobs[k]], true, "");
      close(c.err_fd);
      c.running = false;
      --running;
      const int code = WIFEXITED(wstatus) ? WEXITSTATUS(wstatus) : 128 + WTERMSIG(wstatus);
      for (std::size_t j : c.jobs)
        finish_job(jobs[j], code == 0 || c.jobs.size() > 1, fmt::format("exit status {}: {}", code, c.last_lines));
    }
    const auto now = std::chrono::steady_clock::now();
    if (!root) {
      if (now - last_progress_sent > std::chrono::seconds(10)) {
        last_progress_sent = now;
        SweepMessage p;
        p.kind = SweepMessage::Progress;
        for (const Job& j : jobs)
          if (j.status == 1) p.steps += j.steps_done;
        comm.send(p);
      }
      continue;
    }
    if (options.progress != ProgressMode::None &&
        (now - last_report > std::chrono::seconds(live ? 1 : 60) || running == 0)) {
      last_report = now;
      std::int64_t in_flight = 0;
      for (std::int64_t r : remote_in_flight) in_flight += r;
      int members_running = 0;
      for (const Job& j : jobs)
        if (j.status == 1) {
          in_flight += j.steps_done;
          ++members_running;
        }
      const double elapsed = std::chrono::duration<double>(now - t0).count();
      const double done_steps = static_cast<double>(steps_finished + in_flight);
      const double rate = elapsed > 0 ? done_steps / elapsed : 0;
      const double left = rate > 0 ? (steps_total - steps_reused - done_steps) / rate : NAN;
      const std::string line = fmt::format(
          "[sweep] runs {}/{} done ({} kept, {} failed, {} running)  {:.0f} steps/s  elapsed {}  left {}",
          outcome.runs_done + outcome.runs_reused, outcome.runs_total, outcome.runs_reused, outcome.runs_failed,
          members_running, rate, format_duration(elapsed), format_duration(left));
      if (live) log << '\r' << line << "\033[K" << std::flush;
      else log << line << '\n' << std::flush;
    }
  }
  if (live) log << '\n';
  std::signal(SIGINT, old_int);
  std::signal(SIGTERM, old_term);
  // Every rank ends with rank 0's counts (so that every rank exits with the same status), and with the signal
  // any rank had.
  {
    std::vector<std::int64_t> counts = {outcome.runs_done, outcome.runs_failed};
    comm.broadcast(counts);
    outcome.runs_done = static_cast<int>(counts[0]);
    outcome.runs_failed = static_cast<int>(counts[1]);
    const std::int64_t sig = comm.max(g_sweep_signal);
    if (sig != 0) g_sweep_signal = static_cast<int>(sig);
  }
  if (!root) {
    outcome.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
    if (g_sweep_signal != 0) throw RunError("sweep interrupted (rank " + std::to_string(comm.rank()) + ")", 130);
    return outcome;
  }
  write_sweep_file(outcome.sweep_file, spec, plan, jobs);

  // Similarity checks against their class representative.
  for (const Job& j : jobs) {
    if (!j.check || (j.status != 2 && j.status != 4)) continue;
    const SweepMember& m = plan.members[j.member];
    const SweepMember& rep = plan.members[plan.classes[m.class_id].representative];
    const Job* rj = nullptr;
    for (const Job& q : jobs)
      if (!q.check && q.seed_index == 0 && q.member == plan.classes[m.class_id].representative) rj = &q;
    if (!rj || (rj->status != 2 && rj->status != 4)) continue;
    const NormalisedResults a = normalise(j.results, derive(j.config), j.config);
    const NormalisedResults b = normalise(rj->results, derive(rep.config), rep.config);
    double worst = 0;
    for (int k = 0; k < NormalisedResults::count; ++k) {
      if (std::isnan(a.value[k]) && std::isnan(b.value[k])) continue;  // e.g. I of a negative P_tot in both
      if (std::isnan(a.value[k]) || std::isnan(b.value[k])) {          // defined in one run only: disagree
        worst = INFINITY;
        continue;
      }
      const double diff = std::fabs(a.value[k] - b.value[k]);
      if (diff == 0) continue;
      // Standard errors of (near-)constant series can be 0: round-off of the value is the floor.
      double err = std::hypot(a.stderr_[k], b.stderr_[k]);
      if (!(err > 0)) err = 1e-12 * std::max(std::fabs(a.value[k]), std::fabs(b.value[k]));
      worst = std::max(worst, err > 0 ? diff / err : INFINITY);
    }
    outcome.similarity_deviation.emplace_back(m.index, worst);
    log << fmt::format("[sweep] similarity check: member {} vs member {} (class {}): largest difference {:.2f} "
                       "combined standard errors{}\n",
                       m.index, rep.index, m.class_id, worst, worst <= 3.0 ? "" : "  << outside the error bars");
  }
  if (!outcome.similarity_deviation.empty())
    write_sweep_file(outcome.sweep_file, spec, plan, jobs, outcome.similarity_deviation);
  outcome.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  log << fmt::format("[sweep] {} runs: {} done, {} kept from before, {} failed, in {}; sweep file {}\n",
                     outcome.runs_total, outcome.runs_done, outcome.runs_reused, outcome.runs_failed,
                     format_duration(outcome.wall_seconds), outcome.sweep_file);
  if (g_sweep_signal != 0)
    throw RunError(fmt::format("sweep interrupted by signal {}; complete runs are kept, start it again to resume",
                               static_cast<int>(g_sweep_signal)),
                   130);
  return outcome;
}

}  // namespace sph
