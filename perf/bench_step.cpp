// End-to-end benchmark of Simulation<DefaultExecutionSpace>::step() on the sheared benchmark state of
// bench_common.hpp: the default 1000-particle cell (n_per_side 10) and a 1.25e5-particle cell
// (n_per_side 50), same physics. For each case it reports microseconds per step, steps/s, particle-steps/s,
// the useful floating-point rate (operation counts of bench_common.hpp x pairs / time) next to the machine's
// peak, and the share of each kernel of the step.
//
// The shares come from a replica of the kernel sequence of Simulation::step() (same kernels, same order,
// same arguments, on a copy of the state) with a fence and a timer after each kernel; the fences are added
// by this benchmark (step() has only the one at its end). The replica is checked against step() itself:
// both advance the same state for a few steps and must give the same positions, or the program fails
// (then step() changed and StepReplica::step() below must follow it).
//
//   bench_step [--kokkos-threads=N] [--quick] [--json FILE] [--min-time SECONDS] [--n-per-side LIST]
//   bench_step --help | --print-space
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iostream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <Kokkos_Core.hpp>

#include "bench_common.hpp"
#include "cell_list.hpp"
#include "density.hpp"
#include "forces.hpp"
#include "integrate.hpp"
#include "pair_geometry.hpp"

namespace sphbench {

// Seconds spent in each kernel group, summed over the timed steps.
struct KernelTimes {
  static constexpr int kCount = 5;
  static constexpr const char* kNames[kCount] = {"integrate", "cell_list", "neighbor_list", "density", "forces"};
  double t[kCount] = {0, 0, 0, 0, 0};
  double total() const {
    double s = 0;
    for (const double x : t) s += x;
    return s;
  }
};

// The kernel sequence of Simulation<E>::step() (src/simulation.cpp) on a copy of a Simulation's state,
// with a fence and a timer after every kernel. Lees–Edwards boundaries, as in the benchmark state.
class StepReplica {
 public:
  explicit StepReplica(const sph::Simulation<Exec>& sim)
      : L_(sim.derived().L),
        dt_(sim.time_step()),
        rate_(sim.config().shear.shear_rate),
        params_(sim.params()),
        step_(sim.step_count()),
        x_(to_vector_view("replica::x", sim.positions())),
        v_(to_vector_view("replica::v", sim.velocities())),
        v_pred_("replica::v_pred", sim.n_particles()),
        a_(to_vector_view("replica::a", sim.accelerations())),
        rho_(to_scalar_view("replica::rho", sim.densities())),
        p_(to_scalar_view("replica::p", sim.pressures())) {}

  // Same formula as Simulation::offset(): delta = L (gamma - floor(gamma)), gamma = rate dt step.
  double offset() const {
    const double gamma = rate_ * dt_ * static_cast<double>(step_);
    return L_ * (gamma - std::floor(gamma));
  }

  void step(KernelTimes& times) {
    const Exec exec;
    const double half = 0.5 * dt_;
    const double cutoff = params_.cutoff();
    auto t0 = Clock::now();
    auto lap = [&](int group) {
      exec.fence();
      const auto now = Clock::now();
      times.t[group] += std::chrono::duration<double>(now - t0).count();
      t0 = now;
    };
    sph::kick(exec, v_, v_, a_, half);  // v_half
    lap(0);
    ++step_;
    const sph::LeesEdwardsRemap remap{L_, offset(), rate_ * L_};
    sph::drift_and_remap(exec, x_, v_, dt_, remap);
    lap(0);
    const sph::LeesEdwardsBox box{L_, offset(), rate_ * L_};
    sph::build_cell_list(exec, L_, cutoff, x_, cells_);
    lap(1);
    sph::build_neighbor_list(exec, box, cutoff, x_, cells_, list_);
    lap(2);
    sph::compute_density(exec, box, params_, x_, list_, rho_, p_);
    lap(3);
    sph::kick(exec, v_pred_, v_, a_, half);  // predictor
    lap(0);
    sph::compute_accelerations(exec, box, params_, x_, v_pred_, rho_, p_, list_, a_);
    lap(4);
    sph::kick(exec, v_, v_, a_, half);  // final kick
    lap(0);
  }

  std::int64_t pairs() const { return count_pairs(list_); }
  std::vector<double> positions() const {
    auto h = Kokkos::create_mirror_view_and_copy(Kokkos::HostSpace(), x_);
    std::vector<double> out(3 * h.extent(0));
    for (std::size_t i = 0; i < h.extent(0); ++i)
      for (int a = 0; a < 3; ++a) out[3 * i + a] = h(i, a);
    return out;
  }

 private:
  double L_, dt_, rate_;
  sph::SPHParams params_;
  std::int64_t step_;
  sph::VectorView<Mem> x_, v_, v_pred_, a_;
  sph::ScalarView<Mem> rho_, p_;
  sph::CellList<Mem> cells_;
  sph::NeighborList<Mem> list_;
};

struct Options {
  bool quick = false;
  double min_time = -1.0;  // seconds of timed steps per case and method (< 0: per-case default)
  std::string json;
  std::vector<int> n_per_side = {10, 50};
};

struct CaseResult {
  std::string name;
  int n_per_side = 0;
  int n = 0;
  std::int64_t steps = 0;
  double us_per_step = 0, us_per_step_median = 0;
  double steps_per_second = 0, particle_steps_per_second = 0;
  std::int64_t pairs = 0;
  double flop_per_step = 0, gflops = 0;
  double replica_us_per_step = 0;
  KernelTimes kernels;  // seconds per step
  std::int64_t replica_steps = 0;
  double replica_max_dx = 0;  // after the check steps, in units of s
  double others_cpu = 0;      // share of the machine used by other processes while this case was timed
  bool finite = true;
};

const char* usage() {
  return "usage: bench_step [--kokkos-threads=N] [--quick] [--json FILE] [--min-time SECONDS] [--n-per-side LIST]\n"
         "       bench_step --help | --print-space\n"
         "  Times Simulation<DefaultExecutionSpace>::step() on the sheared benchmark state (perturbed lattice,\n"
         "  streaming velocity, Lees-Edwards offset 0.37 L) and a fenced replica of its kernel sequence.\n"
         "  --quick            a few steps per case (smoke test)\n"
         "  --json FILE        also write the results as JSON\n"
         "  --min-time S       seconds of timed steps per case and method (default 1 for N <= 1e4, else 2)\n"
         "  --n-per-side LIST  comma-separated cases (default 10,50: N = 1000 and 125000)\n"
         "  --print-space      print the execution space and whether it is the host, then exit\n";
}

bool parse_args(int argc, char** argv, Options& o) {
  for (int k = 1; k < argc; ++k) {
    const std::string a = argv[k];
    auto value = [&](const char* flag) -> std::string {
      const std::string f = flag;
      if (a.size() > f.size() && a.compare(0, f.size() + 1, f + "=") == 0) return a.substr(f.size() + 1);
      if (a == f && k + 1 < argc) return argv[++k];
      throw std::invalid_argument(f + " needs a value");
    };
    try {
      if (a == "--quick") {
        o.quick = true;
      } else if (a.rfind("--json", 0) == 0) {
        o.json = value("--json");
      } else if (a.rfind("--min-time", 0) == 0) {
        o.min_time = std::stod(value("--min-time"));
      } else if (a.rfind("--n-per-side", 0) == 0) {
        o.n_per_side.clear();
        std::stringstream list(value("--n-per-side"));
        std::string item;
        while (std::getline(list, item, ',')) {
          const int n = std::stoi(item);
          if (n < 5 || n > 200) throw std::invalid_argument("--n-per-side values must lie in 5..200 (2h < L/2)");
          o.n_per_side.push_back(n);
        }
        if (o.n_per_side.empty()) throw std::invalid_argument("--n-per-side needs at least one value");
      } else {
        std::cerr << "bench_step: unknown argument '" << a << "'\n" << usage();
        return false;
      }
    } catch (const std::exception& e) {
      std::cerr << "bench_step: bad argument '" << a << "': " << e.what() << "\n" << usage();
      return false;
    }
  }
  return true;
}

double max_abs_difference(const std::vector<double>& a, const std::vector<double>& b, double L) {
  double m = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    double d = std::fabs(a[i] - b[i]);
    d = std::min(d, std::fabs(L - d));  // a particle on the seam may sit at -L/2 in one and +L/2 in the other
    m = std::max(m, d);
  }
  return m;
}

CaseResult run_case(int n_per_side, const Options& opt) {
  CaseResult r;
  r.n_per_side = n_per_side;
  r.name = n_per_side == 10 ? "default" : "cell" + std::to_string(n_per_side);
  sph::Simulation<Exec> sim = sheared_simulation(n_per_side);
  r.n = sim.n_particles();
  const double min_time = opt.min_time >= 0 ? opt.min_time : (opt.quick ? 0.02 : (r.n <= 10000 ? 1.0 : 2.0));
  const std::int64_t min_steps = opt.quick ? 2 : 10;
  const int warmup = opt.quick ? 1 : 5;

  // Replica check: the same state advanced by step() and by the replica must agree.
  {
    StepReplica replica(sim);
    KernelTimes scratch;
    const int check_steps = 3;
    for (int k = 0; k < check_steps; ++k) {
      sim.step();
      replica.step(scratch);
    }
    r.replica_max_dx = max_abs_difference(sim.positions(), replica.positions(), sim.derived().L) / sim.derived().s;
  }

  for (int k = 0; k < warmup; ++k) sim.step();
  std::vector<double> per_step;
  const OtherLoad others;
  const auto t_start = Clock::now();
  while (static_cast<std::int64_t>(per_step.size()) < min_steps || seconds_since(t_start) < min_time) {
    const auto t0 = Clock::now();
    sim.step();  // ends with a fence of the execution space
    per_step.push_back(seconds_since(t0));
  }
  const double total = seconds_since(t_start);
  r.steps = static_cast<std::int64_t>(per_step.size());
  r.us_per_step = 1e6 * total / static_cast<double>(r.steps);
  std::vector<double> sorted = per_step;
  std::sort(sorted.begin(), sorted.end());
  r.us_per_step_median = 1e6 * sorted[sorted.size() / 2];
  r.steps_per_second = 1e6 / r.us_per_step;
  r.particle_steps_per_second = r.steps_per_second * r.n;

  // Fenced replica from the current state.
  StepReplica replica(sim);
  KernelTimes times;
  for (int k = 0; k < warmup; ++k) replica.step(times);
  times = KernelTimes();
  const auto t_rep = Clock::now();
  while (r.replica_steps < min_steps || seconds_since(t_rep) < min_time) {
    replica.step(times);
    ++r.replica_steps;
  }
  r.others_cpu = others.fraction();
  for (double& t : times.t) t /= static_cast<double>(r.replica_steps);
  r.kernels = times;
  r.replica_us_per_step = 1e6 * times.total();
  r.pairs = replica.pairs();
  r.flop_per_step = flops_per_step(r.n, r.pairs);
  r.gflops = r.flop_per_step / (r.us_per_step * 1e-6) * 1e-9;
  for (const double rho : sim.densities())
    if (!std::isfinite(rho)) r.finite = false;
  return r;
}

std::string compiled_isa() {
#if defined(__AVX512F__)
  return "AVX-512F";
#elif defined(__AVX2__) && defined(__FMA__)
  return "AVX2+FMA";
#elif defined(__AVX__)
  return "AVX";
#elif defined(__SSE2__)
  return "SSE2 (x86-64 baseline, no -march)";
#else
  return "unknown";
#endif
}

}  // namespace sphbench

int main(int argc, char** argv) {
  using namespace sphbench;
  for (int k = 1; k < argc; ++k) {
    if (std::strcmp(argv[k], "--help") == 0 || std::strcmp(argv[k], "-h") == 0) {
      std::cout << usage();
      return 0;
    }
    if (std::strcmp(argv[k], "--print-space") == 0) {
      std::cout << Exec::name() << ' ' << (Kokkos::SpaceAccessibility<Exec, Kokkos::HostSpace>::accessible ? "host" : "device")
                << '\n';
      return 0;
    }
  }
  Kokkos::ScopeGuard guard(argc, argv);
  Options opt;
  if (!parse_args(argc, argv, opt)) return 2;

  const Machine m = detect_machine();
  const int threads = Exec().concurrency();
  const std::string load = load_average();
  const double measured_mhz = m.on_host && !opt.quick ? measure_clock_mhz() : 0.0;
  const int peak_cores = std::min(threads, m.physical_cores);
  const double peak_threads = m.on_host ? m.peak_gflops(peak_cores) : 0.0;
  const double peak_machine = m.peak_gflops(m.physical_cores);

  std::vector<CaseResult> results;
  for (const int n : opt.n_per_side) results.push_back(run_case(n, opt));

  // ---- Table ----
  std::printf("bench_step: Simulation<%s>::step(), %d thread%s, Kokkos %s, %s\n", Exec::name(), threads,
              threads == 1 ? "" : "s", sph::kokkos_version_string().c_str(), sph::utc_now().c_str());
  std::printf("machine: %s, nproc %d, %d cores, %.0f MHz (/proc/cpuinfo)%s, load average %s\n", m.cpu_model.c_str(),
              m.logical_cpus, m.physical_cores, m.mhz,
              measured_mhz > 0 ? (", " + std::to_string(static_cast<int>(std::lround(measured_mhz))) + " MHz measured").c_str()
                               : "",
              load.c_str());
  std::printf("peak (DP): %d cores x %.3f GHz x %d FLOP/cycle (%s) = %.1f GFLOP/s; for the %d core%s used: %.1f GFLOP/s"
              "%s\n",
              m.physical_cores, m.mhz * 1e-3, m.dp_flop_per_cycle, m.isa.c_str(), peak_machine, peak_cores,
              peak_cores == 1 ? "" : "s", peak_threads, m.on_host ? "" : " (not comparable: device execution space)");
  std::printf("compiled for: %s\n", compiled_isa().c_str());
  std::printf("state: sc lattice h = s, perturbed +-0.2 s (no packing), streaming velocity, Lees-Edwards offset 0.37 L\n\n");
  std::printf("%-8s %8s %6s %10s %10s %9s %14s %10s %8s %7s %8s\n", "case", "N", "steps", "us/step", "median",
              "steps/s", "particle-st/s", "pairs/step", "GFLOP/s", "%peak", "others%");
  for (const auto& r : results)
    std::printf("%-8s %8d %6lld %10.1f %10.1f %9.1f %14.4g %10lld %8.2f %7.2f %8.1f\n", r.name.c_str(), r.n,
                static_cast<long long>(r.steps), r.us_per_step, r.us_per_step_median, r.steps_per_second,
                r.particle_steps_per_second, static_cast<long long>(r.pairs), r.gflops,
                peak_threads > 0 ? 100.0 * r.gflops / peak_threads : 0.0, 100.0 * r.others_cpu);
  std::printf("(others%%: share of the machine used by other processes while the case ran; above a few %% the "
              "figures are low)\n");
  std::printf("\nper-kernel share of the step (fenced replica of Simulation::step(), us/step and %% of the replica)\n");
  std::printf("%-8s", "case");
  for (const char* k : KernelTimes::kNames) std::printf(" %20s", k);
  std::printf(" %10s %10s\n", "replica", "step()");
  for (const auto& r : results) {
    std::printf("%-8s", r.name.c_str());
    for (int g = 0; g < KernelTimes::kCount; ++g) {
      char cell[40];
      std::snprintf(cell, sizeof cell, "%.1f (%.1f%%)", 1e6 * r.kernels.t[g], 100.0 * r.kernels.t[g] / r.kernels.total());
      std::printf(" %20s", cell);
    }
    std::printf(" %10.1f %10.1f\n", r.replica_us_per_step, r.us_per_step);
  }
  std::printf("\nuseful FLOP per pair: density %.0f, forces %.0f; per particle: %.0f (EOS %.0f, force prefactors %.0f, "
              "integration %.0f)\n",
              kFlopDensityPair, kFlopForcePair, kFlopDensityParticle + kFlopForceParticle + kFlopIntegrateParticle,
              kFlopDensityParticle, kFlopForceParticle, kFlopIntegrateParticle);
  std::printf("kernel rates (replica):");
  for (const auto& r : results)
    std::printf("  %s: density %.2f GFLOP/s, forces %.2f GFLOP/s;", r.name.c_str(),
                (r.pairs * kFlopDensityPair + r.n * kFlopDensityParticle) / r.kernels.t[3] * 1e-9,
                (r.pairs * kFlopForcePair + r.n * kFlopForceParticle) / r.kernels.t[4] * 1e-9);
  std::printf("\n");

  int status = 0;
  for (const auto& r : results) {
    if (r.replica_max_dx > 1e-9) {
      std::fprintf(stderr,
                   "bench_step: the replica of step() differs from Simulation::step() for %s (max |dx| = %.3g s after 3 "
                   "steps): step() changed, update StepReplica::step() in perf/bench_step.cpp\n",
                   r.name.c_str(), r.replica_max_dx);
      status = 1;
    }
    if (!r.finite) {
      std::fprintf(stderr, "bench_step: non-finite density after the timed steps for %s\n", r.name.c_str());
      status = 1;
    }
  }

  // ---- JSON ----
  if (!opt.json.empty()) {
    std::ofstream out(opt.json);
    if (!out) {
      std::fprintf(stderr, "bench_step: cannot write %s\n", opt.json.c_str());
      return 1;
    }
    out << "{\n  \"context\": {\n"
        << "    \"date\": " << json_string(sph::utc_now()) << ",\n"
        << "    \"benchmark\": \"bench_step\",\n"
        << "    \"execution_space\": " << json_string(Exec::name()) << ",\n"
        << "    \"threads\": " << threads << ",\n"
        << "    \"kokkos_version\": " << json_string(sph::kokkos_version_string()) << ",\n"
        << "    \"cpu_model\": " << json_string(m.cpu_model) << ",\n"
        << "    \"nproc\": " << m.logical_cpus << ",\n"
        << "    \"physical_cores\": " << m.physical_cores << ",\n"
        << "    \"cpu_mhz\": " << json_number(m.mhz) << ",\n"
        << "    \"measured_mhz\": " << json_number(measured_mhz > 0 ? measured_mhz : NAN) << ",\n"
        << "    \"isa\": " << json_string(m.isa) << ",\n"
        << "    \"compiled_isa\": " << json_string(compiled_isa()) << ",\n"
        << "    \"dp_flop_per_cycle_per_core\": " << m.dp_flop_per_cycle << ",\n"
        << "    \"peak_gflops_machine\": " << json_number(peak_machine) << ",\n"
        << "    \"peak_gflops_threads\": " << json_number(m.on_host ? peak_threads : NAN) << ",\n"
        << "    \"load_average_at_start\": " << json_string(load) << ",\n"
        << "    \"quick\": " << (opt.quick ? "true" : "false") << ",\n"
        << "    \"flop_per_pair\": {\"density\": " << kFlopDensityPair << ", \"forces\": " << kFlopForcePair << "},\n"
        << "    \"flop_per_particle\": {\"density\": " << kFlopDensityParticle << ", \"forces\": " << kFlopForceParticle
        << ", \"integrate\": " << kFlopIntegrateParticle << "}\n  },\n  \"cases\": [\n";
    for (std::size_t c = 0; c < results.size(); ++c) {
      const auto& r = results[c];
      out << "    {\"name\": " << json_string(r.name) << ", \"n_per_side\": " << r.n_per_side << ", \"n_particles\": " << r.n
          << ", \"steps\": " << r.steps << ", \"us_per_step\": " << json_number(r.us_per_step)
          << ", \"us_per_step_median\": " << json_number(r.us_per_step_median)
          << ", \"steps_per_second\": " << json_number(r.steps_per_second)
          << ", \"particle_steps_per_second\": " << json_number(r.particle_steps_per_second)
          << ", \"pairs_per_step\": " << r.pairs << ", \"flop_per_step\": " << json_number(r.flop_per_step)
          << ", \"gflops\": " << json_number(r.gflops)
          << ", \"fraction_of_peak\": " << json_number(peak_threads > 0 ? r.gflops / peak_threads : NAN)
          << ", \"replica_steps\": " << r.replica_steps
          << ", \"replica_us_per_step\": " << json_number(r.replica_us_per_step)
          << ", \"replica_max_dx_over_s\": " << json_number(r.replica_max_dx)
          << ", \"others_cpu\": " << json_number(r.others_cpu) << ",\n     \"kernels_us_per_step\": {";
      for (int g = 0; g < KernelTimes::kCount; ++g)
        out << (g ? ", " : "") << json_string(KernelTimes::kNames[g]) << ": " << json_number(1e6 * r.kernels.t[g]);
      out << "}}" << (c + 1 < results.size() ? "," : "") << "\n";
    }
    out << "  ]\n}\n";
  }
  return status;
}
