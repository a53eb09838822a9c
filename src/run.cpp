#include "run.hpp"

#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <ctime>
#include <iostream>
#include <limits>
#include <sstream>

#include <unistd.h>

#include <fmt/format.h>

#include "averaging.hpp"
#include "run_file.hpp"
#include "simulation.hpp"
#include "text_util.hpp"
#include "sphshear_config.hpp"

namespace sph {

namespace {

using Clock = std::chrono::steady_clock;

// Set by SIGINT/SIGTERM; the time loop stops at the next step, writes what it has and reports.
volatile std::sig_atomic_t g_stop_signal = 0;
extern "C" void on_stop_signal(int sig) { g_stop_signal = sig; }

// Installs the handlers for the lifetime of a run and restores the previous ones afterwards.
class SignalGuard {
 public:
  SignalGuard() {
    g_stop_signal = 0;
    old_int_ = std::signal(SIGINT, on_stop_signal);
    old_term_ = std::signal(SIGTERM, on_stop_signal);
  }
  ~SignalGuard() {
    std::signal(SIGINT, old_int_);
    std::signal(SIGTERM, old_term_);
  }

 private:
  void (*old_int_)(int);
  void (*old_term_)(int);
};

template <class E>
std::string describe_space(const E& exec) {
  const int c = exec.concurrency();
  return fmt::format("{} ({} {})", E::name(), c, c == 1 ? "thread" : "threads");
}

// Progress of the time loop: a live line on a terminal, log lines otherwise.
class Progress {
 public:
  Progress(ProgressMode mode, std::ostream& out, std::int64_t total)
      : out_(out), total_(total), start_(Clock::now()), last_(start_) {
    if (mode == ProgressMode::Auto) mode = isatty(STDERR_FILENO) && &out == &std::cerr ? ProgressMode::Auto : ProgressMode::Lines;
    mode_ = mode;
  }
  void update(std::int64_t step, double strain) {
    if (mode_ == ProgressMode::None) return;
    const auto now = Clock::now();
    const double since = std::chrono::duration<double>(now - last_).count();
    const double elapsed = std::chrono::duration<double>(now - start_).count();
    const int percent = total_ > 0 ? static_cast<int>(100 * step / total_) : 100;
    bool show = false;
    if (mode_ == ProgressMode::Auto) {
      show = since >= 0.2 || step == total_;
    } else {
      show = (percent / 10 > last_decile_) || since >= 60.0 || step == total_;
    }
    if (!show) return;
    last_ = now;
    last_decile_ = percent / 10;
    const double rate = elapsed > 0 ? step / elapsed : 0.0;
    const double left = rate > 0 ? (total_ - step) / rate : NAN;
    const std::string line = fmt::format("step {}/{} ({:3d}%)  strain {:.3g}  {:.0f} steps/s  elapsed {}  left {}",
                                         step, total_, percent, strain, rate, format_duration(elapsed),
                                         format_duration(left));
    if (mode_ == ProgressMode::Auto) {
      out_ << '\r' << line << "\033[K" << std::flush;
      live_ = true;
    } else {
      out_ << "[sphshear] " << line << '\n' << std::flush;
    }
  }
  void finish() {
    if (live_) out_ << '\n' << std::flush;
    live_ = false;
  }
  ~Progress() { finish(); }

 private:
  std::ostream& out_;
  ProgressMode mode_ = ProgressMode::Lines;
  std::int64_t total_;
  Clock::time_point start_, last_;
  int last_decile_ = 0;
  bool live_ = false;
};

bool finite_sample(const Sample& s) {
  for (const Tensor* t : {&s.stress_kinetic, &s.stress_potential, &s.stress_dissipative})
    for (double x : *t)
      if (!std::isfinite(x)) return false;
  return std::isfinite(s.density_mean) && std::isfinite(s.pressure_eos_mean) && std::isfinite(s.kinetic_energy_peculiar);
}

}  // namespace

template <class E>
RunSummary run_case(const Config& config, const RunOptions& options) {
  std::ostream& log = options.log ? *options.log : std::cerr;
  const bool quiet = options.progress == ProgressMode::None;
  validate(config);
  RunSummary summary;
  summary.config = config;
  summary.derived = derive(config);
  const Derived& d = summary.derived;
  if (config.shear.shear_rate <= 0.0)
    throw RunError("shear.shear_rate = 0 gives no run length (n_steps = total_strain / (shear_rate dt)); "
                   "set shear.shear_rate > 0",
                   2);
  E exec;
  summary.execution_space = describe_space(exec);

  Simulation<E> sim(config, Boundary::LeesEdwards, exec);

  // Step limit: refuse long runs unless allowed, with an estimate from a short timing of this very case.
  if (d.n_steps > config.run.step_limit && !(options.allow_long || config.run.allow_long)) {
    sim.set_streaming_velocity();
    sim.prepare();
    const auto t0 = Clock::now();
    int timed = 0;
    while (timed < 20 || std::chrono::duration<double>(Clock::now() - t0).count() < 0.2) {
      sim.step();
      ++timed;
    }
    const double per_step = std::chrono::duration<double>(Clock::now() - t0).count() / timed;
    throw RunError(fmt::format("this run needs {} steps, above run.step_limit = {}; estimated time {} at {:.0f} "
                               "steps/s measured here. Allow it with --allow-long or --set run.allow_long=true",
                               d.n_steps, config.run.step_limit, format_duration(per_step * d.n_steps),
                               1.0 / per_step),
                   3);
  }

  // Initial state: lattice, optional perturbation, packing, then the streaming velocity.
  const auto tp = Clock::now();
  sim.set_lattice();
  if (config.packing.perturbation > 0.0)
    sim.perturb(config.packing.perturbation, static_cast<std::uint64_t>(config.packing.seed));
  try {
    summary.packing = sim.pack();
  } catch (const std::runtime_error& e) {
    throw RunError(e.what(), 4);
  }
  summary.packing_seconds = std::chrono::duration<double>(Clock::now() - tp).count();
  if (!quiet)
    log << fmt::format("[sphshear] packing: {} steps, max|grad Gamma| s = {:.2e}, <Gamma> = {:.8f}, resting "
                       "P_tot = {:.6g} Pa, <rho> = {:.6f} kg/m^3 ({:.2f} s)\n",
                       summary.packing.steps, summary.packing.max_grad_gamma, summary.packing.mean_gamma,
                       summary.packing.resting_pressure, summary.packing.resting_density_mean, summary.packing_seconds);
  sim.set_streaming_velocity();
  sim.prepare();

  std::unique_ptr<RunFileWriter> file;
  if (options.write_file) {
    RunHeader header;
    header.config = config;
    header.derived = d;
    header.code_version = SPHSHEAR_VERSION_STRING;
    header.kokkos_version = kokkos_version_string();
    header.execution_space = summary.execution_space;
    header.created_utc = utc_now();
    header.packing = summary.packing;
    try {
      file = std::make_unique<RunFileWriter>(config.output.file, header);
    } catch (const std::exception& e) {
      throw RunError(fmt::format("cannot create output.file = '{}': {}", config.output.file, e.what()), 5);
    }
    summary.file = config.output.file;
    file->write_snapshot(sim.snapshot());
  }
  if (!quiet)
    log << fmt::format("[sphshear] run: N = {}, dt = {:.6g} s, {} steps to strain {}, Re = {:.4g}, Ma = {:.4g}, on {}\n",
                       d.n_particles, d.dt, d.n_steps, config.shear.total_strain, d.Re, d.Ma, summary.execution_space);

  Averager averager(config, d);
  std::vector<Sample> pending;
  auto last_flush = Clock::now();
  auto flush_samples = [&](bool force) {
    if (!file || pending.empty()) return;
    if (!force && pending.size() < 256 && std::chrono::duration<double>(Clock::now() - last_flush).count() < 30.0) return;
    file->append_samples(pending);
    file->flush();
    pending.clear();
    last_flush = Clock::now();
  };
  auto fail = [&](const std::string& reason, int code) {
    flush_samples(true);
    if (file) file->set_status("failed: " + reason);
    throw RunError(reason + (file ? fmt::format(" (everything up to here is in {})", summary.file) : std::string()),
                   code);
  };
  auto take_sample = [&]() {
    const Sample s = sim.sample();
    if (!finite_sample(s))
      fail(fmt::format("non-finite state (NaN or Inf) at step {}, strain {:.6g}: the run is unstable", s.step, s.strain), 6);
    averager.add(s);
    if (file) pending.push_back(s);
  };

  SignalGuard signals;
  Progress progress(options.progress, log, d.n_steps);
  const std::int64_t sample_every = config.output.sample_every, snapshot_every = config.output.snapshot_every;
  take_sample();
  const auto t0 = Clock::now();
  for (std::int64_t k = 1; k <= d.n_steps; ++k) {
    sim.step();
    if (k == options.inject_nan_at_step) {
      std::vector<double> v = sim.velocities();
      v[0] = std::numeric_limits<double>::quiet_NaN();
      sim.set_state(sim.positions(), v);
    }
    if (k == options.raise_sigint_at_step) std::raise(SIGINT);
    if (k % sample_every == 0 || k == d.n_steps) take_sample();
    if (file && snapshot_every > 0 && k % snapshot_every == 0 && k != d.n_steps) file->write_snapshot(sim.snapshot());
    flush_samples(false);
    progress.update(k, sim.strain());
    if (g_stop_signal != 0) {
      progress.finish();
      fail(fmt::format("interrupted by signal {} at step {} of {}", static_cast<int>(g_stop_signal), k, d.n_steps), 130);
    }
  }
  summary.wall_seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  progress.finish();
  summary.steps = d.n_steps;
  summary.microseconds_per_step = 1e6 * summary.wall_seconds / std::max<std::int64_t>(1, d.n_steps);
  summary.results = averager.results();
  if (file) {
    flush_samples(true);
    file->write_snapshot(sim.snapshot());
    file->write_results(summary.results);
    file->set_status("complete");
  }
  return summary;
}

std::string format_results_table(const RunSummary& r) {
  const Derived& d = r.derived;
  const Results& s = r.results;
  std::ostringstream out;
  auto row = [&](const char* name, const Estimate& e, double scale, const char* scale_name, const char* unit) {
    out << fmt::format("  {:<18} {:>14.6g} ± {:<10.2g} {:<6} {:>12.6g} ± {:.2g}  ({})\n", name, e.value, e.stderr_, unit,
                       e.value / scale, e.stderr_ / scale, scale_name);
  };
  out << fmt::format("sphshear results: s = {:g} m, shear rate = {:g} 1/s, eta0 = {:g} Pa s, B = {:g} Pa\n",
                     r.config.particles.spacing, r.config.shear.shear_rate, r.config.fluid.eta0, r.config.fluid.B);
  out << fmt::format("  Re = {:.6g}, Ma = {:.6g}, Re_system = {:.6g}; N = {}, {} steps of dt = {:.6g} s\n", d.Re, d.Ma,
                     d.Re_system, d.n_particles, r.steps, d.dt);
  out << fmt::format("  averages over strain {:g}..{:g} ({} samples), standard errors by block averaging\n",
                     s.averaging_start_strain, r.config.shear.total_strain, s.n_samples_averaged);
  out << fmt::format("  {:<18} {:>14} {:>13} {:<6} {:>12}\n", "quantity", "value", "stderr", "unit", "normalised");
  row("S_kin", s.S_kin, d.Sigma_shear, "/ Sigma_shear", "Pa");
  row("S_pot", s.S_pot, d.Sigma_shear, "/ Sigma_shear", "Pa");
  row("S_diss", s.S_diss, d.Sigma_shear, "/ Sigma_shear", "Pa");
  row("S_tot", s.S_tot, d.Sigma_shear, "/ Sigma_shear", "Pa");
  row("P_tot", s.P_tot, d.Sigma_stiff, "/ Sigma_stiff", "Pa");
  row("<P_eos>", s.pressure_eos_mean, d.Sigma_stiff, "/ Sigma_stiff", "Pa");
  row("<rho>", s.density_mean, r.config.fluid.rho0, "/ rho0", "kg/m3");
  row("I", s.I, 1.0, "inertial number", "-");
  out << fmt::format("  packing: {} steps, resting P_tot = {:.6g} Pa, <Gamma> = {:.8f}\n", r.packing.steps,
                     r.packing.resting_pressure, r.packing.mean_gamma);
  out << fmt::format("  time loop: {:.2f} s, {:.1f} us/step, {:.3g} particle-steps/s on {}\n", r.wall_seconds,
                     r.microseconds_per_step, d.n_particles * 1e6 / r.microseconds_per_step, r.execution_space);
  if (!r.file.empty()) out << "  run file: " << r.file << "\n";
  return out.str();
}

#if defined(SPHSHEAR_BACKEND_CUDA)
using BuildExecutionSpace = Kokkos::Cuda;
#elif defined(SPHSHEAR_BACKEND_HIP)
#if KOKKOS_VERSION >= 40000
using BuildExecutionSpace = Kokkos::HIP;
#else
using BuildExecutionSpace = Kokkos::Experimental::HIP;
#endif
#elif defined(SPHSHEAR_BACKEND_SERIAL)
using BuildExecutionSpace = Kokkos::Serial;
#else
using BuildExecutionSpace = Kokkos::OpenMP;
#endif

RunSummary run_case_default(const Config& config, const RunOptions& options) {
  return run_case<BuildExecutionSpace>(config, options);
}

std::string default_execution_space_description() { return describe_space(BuildExecutionSpace()); }

#ifdef KOKKOS_ENABLE_SERIAL
template RunSummary run_case<Kokkos::Serial>(const Config&, const RunOptions&);
#endif
#ifdef KOKKOS_ENABLE_OPENMP
template RunSummary run_case<Kokkos::OpenMP>(const Config&, const RunOptions&);
#endif
#ifdef KOKKOS_ENABLE_CUDA
template RunSummary run_case<Kokkos::Cuda>(const Config&, const RunOptions&);
#endif
#ifdef KOKKOS_ENABLE_HIP
#if KOKKOS_VERSION >= 40000
template RunSummary run_case<Kokkos::HIP>(const Config&, const RunOptions&);
#else
template RunSummary run_case<Kokkos::Experimental::HIP>(const Config&, const RunOptions&);
#endif
#endif

}  // namespace sph
