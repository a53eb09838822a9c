// End-to-end benchmark of Simulation<DefaultExecutionSpace>::step() on the sheared benchmark state of
// bench_common.hpp: the default 1000-particle cell (n_per_side 10) and a 1.25e5-particle cell
// (n_per_side 50), same physics, each with every run.neighbor_skin of --skin (default 0.3, the stored Verlet
// list, and 0, a rebuild every step). For each case it reports microseconds per step, steps/s,
// particle-steps/s, the useful floating-point rate (operation counts of bench_common.hpp x pairs / time) next
// to the machine's peak, the rebuilds of the stored list per 100 steps, and the share of each phase of the
// step.
//
// The shares come from a second timed loop of the same step() with a StepTimer set
// (Simulation::set_step_timer, src/engine/ensemble.hpp): step() then fences and times each of its phases
// (kick_drift, displacement, rebuild, filter, density with the predictor, forces with the final kick). No
// copy of the kernel sequence is needed. With a timer the phases run as separate launches: where the first
// loop's step() runs in one launch (CPUs, kernels/step_launch.hpp), the phase loop's `fenced` time includes
// the fork and join that the single launch saves.
//
// Where the steps are device-resident (GPUs: Ensemble::resident_steps_apply), both modes time them as a run
// takes them, Ensemble::advance over stretches of 10 steps (a run's samples), each step a tenth of a stretch.
//
// The ensemble mode times Ensemble<DefaultExecutionSpace>::step() with K members (--ensemble, default
// 1,2,4,8) of the 1000-particle case, each perturbed with its own seed: the throughput of K cells advanced
// by the same launches.
//
//   bench_step [--kokkos-threads=N] [--quick] [--json FILE] [--min-time SECONDS] [--n-per-side LIST]
//              [--skin LIST] [--ensemble LIST]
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
#include <type_traits>
#include <utility>
#include <vector>

#include <Kokkos_Core.hpp>

#include "app/kokkos_args.hpp"
#include "bench_common.hpp"
#include "engine/openmp_wait.hpp"
#include "cell_list.hpp"
#include "engine/ensemble.hpp"
#include "pair_geometry.hpp"
#include "engine/simulation.hpp"

namespace sphbench {

// The steps between a run's samples (output.sample_every's default): the stretch of a device-resident advance.
constexpr int kRunStretch = 10;

// Seconds spent in each phase of Simulation::step() (src/engine/ensemble.hpp, StepTimer), per step. The phases are
// those StepTimer has: kick_drift, displacement (the rebuild test), rebuild (cell list + stored list),
// filter (the exact list from the stored one), density (with the predictor) and forces (with the final
// kick). The filter phase is taken only if StepTimer has one: an engine that fuses the filter into the
// density launch times both as "density".
template <class T, class = void>
struct HasFilterPhase : std::false_type {};
template <class T>
struct HasFilterPhase<T, std::void_t<decltype(std::declval<const T&>().filter)>> : std::true_type {};

struct KernelTimes {
  std::vector<std::string> names;
  std::vector<double> t;
  double total() const {
    double s = 0;
    for (const double x : t) s += x;
    return s;
  }
  // Seconds per step of the named phase (0 if StepTimer has no such phase).
  double of(const std::string& name) const {
    for (std::size_t g = 0; g < names.size(); ++g)
      if (names[g] == name) return t[g];
    return 0.0;
  }
  template <class Timer>
  static KernelTimes from(const Timer& st) {
    KernelTimes k;
    const double n = st.steps > 0 ? static_cast<double>(st.steps) : 1.0;
    auto add = [&](const char* name, double seconds) {
      k.names.push_back(name);
      k.t.push_back(seconds / n);
    };
    add("kick_drift", st.kick_drift);
    add("displacement", st.displacement);
    add("rebuild", st.rebuild);
    if constexpr (HasFilterPhase<Timer>::value) add("filter", st.filter);
    add("density", st.density);
    add("forces", st.forces);
    return k;
  }
};

struct Options {
  bool quick = false;
  double min_time = -1.0;  // seconds of timed steps per case and loop (< 0: per-case default)
  std::string json;
  std::vector<int> n_per_side = {10, 50};
  std::vector<double> skins = {0.3, 0.0};
  std::vector<std::string> pair_lists = {"auto"};
  std::vector<int> ensemble = {1, 2, 4, 8};  // empty: no ensemble mode
};

struct CaseResult {
  std::string name;  // default, cell50, ...
  double skin = 0;   // run.neighbor_skin as configured
  double effective_skin = 0;
  bool half = false;  // run.pair_list as resolved: half list (each pair once) or full
  bool geometry = false;  // the exact list keeps the pair geometry (SPHSHEAR_PAIR_GEOMETRY, Ensemble)
  int n_per_side = 0;
  int n = 0;
  std::int64_t steps = 0;  // plain loop
  double us_per_step = 0, us_per_step_median = 0;
  double steps_per_second = 0, particle_steps_per_second = 0;
  std::int64_t builds = 0;  // list builds during the plain loop
  std::int64_t pairs = 0;   // exact list (within 2h) after the timed steps
  double flop_per_step = 0, gflops = 0;
  std::int64_t timed_steps = 0;     // phase-timed loop
  double timed_us_per_step = 0;     // wall time per step of the phase-timed loop (fences included)
  KernelTimes kernels;              // seconds per step of each phase
  std::int64_t rebuilds = 0;        // StepTimer::rebuilds over the phase-timed loop
  double others_cpu = 0;            // share of the machine used by other processes while this case was timed
  bool finite = true;
  std::string label() const;
  double us_per_rebuild() const {  // rebuild phase time per rebuild (cell list + stored list)
    return rebuilds > 0 ? 1e6 * kernels.of("rebuild") * static_cast<double>(timed_steps) / static_cast<double>(rebuilds)
                        : NAN;
  }
  double rebuilds_per_100_steps() const {
    return timed_steps > 0 ? 100.0 * static_cast<double>(rebuilds) / static_cast<double>(timed_steps) : 0.0;
  }
};

struct EnsembleResult {
  int members = 0;
  int n = 0;  // particles per member
  double skin = 0;
  bool geometry = false;
  std::int64_t steps = 0;
  double us_per_step = 0, us_per_step_median = 0;  // per ensemble step (all K members)
  double member_steps_per_second = 0, particle_steps_per_second = 0;
  std::int64_t builds = 0;  // list builds of all members during the timed steps
  double others_cpu = 0;
  bool finite = true;
  double rebuilds_per_100_member_steps() const {
    return steps > 0 ? 100.0 * static_cast<double>(builds) / (static_cast<double>(steps) * members) : 0.0;
  }
};

std::string skin_string(double skin) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", skin);
  return buf;
}
std::string CaseResult::label() const { return name + "/skin" + skin_string(skin) + (half ? "/half" : "/full"); }

const char* usage() {
  return "usage: bench_step [--kokkos-threads=N] [--quick] [--json FILE] [--min-time SECONDS] [--n-per-side LIST]\n"
         "                  [--skin LIST] [--pair-list LIST] [--ensemble LIST]\n"
         "       bench_step --help | --print-space\n"
         "  Times Simulation<DefaultExecutionSpace>::step() on the sheared benchmark state (perturbed lattice,\n"
         "  streaming velocity, Lees-Edwards offset 0.37 L), then again with its phases fenced and timed\n"
         "  (StepTimer), and Ensemble::step() with K members of the 1000-particle case.\n"
         "  --quick            a few steps per case (smoke test)\n"
         "  --json FILE        also write the results as JSON\n"
         "  --min-time S       seconds of timed steps per case and loop (default 1 for N <= 1e4, else 2)\n"
         "  --n-per-side LIST  comma-separated cases (default 10,50: N = 1000 and 125000)\n"
         "  --skin LIST        run.neighbor_skin values, in units of h, each case runs with each (default 0.3,0;\n"
         "                     0 rebuilds the neighbour list every step)\n"
         "  --pair-list LIST   run.pair_list values (auto, half, full), each case runs with each (default auto:\n"
         "                     half on the host, full on GPUs)\n"
         "  --ensemble LIST    member counts K of the ensemble mode on N = 1000, with the first skin (default\n"
         "                     1,2,4,8; 0 or an empty list: no ensemble mode)\n"
         "  --print-space      print the execution space and whether it is the host, then exit\n";
}

template <class T, class Parse>
std::vector<T> parse_list(const std::string& text, Parse&& parse) {
  std::vector<T> out;
  std::stringstream list(text);
  std::string item;
  while (std::getline(list, item, ','))
    if (!item.empty()) out.push_back(parse(item));
  return out;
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
    auto is = [&](const char* flag) {
      const std::string f = flag;
      return a == f || a.compare(0, f.size() + 1, f + "=") == 0;
    };
    try {
      if (a == "--quick") {
        o.quick = true;
      } else if (is("--json")) {
        o.json = value("--json");
      } else if (is("--min-time")) {
        o.min_time = std::stod(value("--min-time"));
      } else if (is("--n-per-side")) {
        o.n_per_side = parse_list<int>(value("--n-per-side"), [](const std::string& s) {
          const int n = std::stoi(s);
          if (n < 5 || n > 200) throw std::invalid_argument("--n-per-side values must lie in 5..200 (2h < L/2)");
          return n;
        });
        if (o.n_per_side.empty()) throw std::invalid_argument("--n-per-side needs at least one value");
      } else if (is("--skin")) {
        o.skins = parse_list<double>(value("--skin"), [](const std::string& s) {
          const double v = std::stod(s);
          if (!(v >= 0 && v <= 1)) throw std::invalid_argument("--skin values must lie in 0..1 (run.neighbor_skin)");
          return v;
        });
        if (o.skins.empty()) throw std::invalid_argument("--skin needs at least one value");
      } else if (is("--pair-list")) {
        o.pair_lists = parse_list<std::string>(value("--pair-list"), [](const std::string& s) {
          if (s != "auto" && s != "half" && s != "full")
            throw std::invalid_argument("--pair-list values are auto, half or full (run.pair_list)");
          return s;
        });
        if (o.pair_lists.empty()) throw std::invalid_argument("--pair-list needs at least one value");
      } else if (is("--ensemble")) {
        o.ensemble = parse_list<int>(value("--ensemble"), [](const std::string& s) {
          const int v = std::stoi(s);
          if (v < 0 || v > 1024) throw std::invalid_argument("--ensemble values must lie in 0..1024");
          return v;
        });
        o.ensemble.erase(std::remove(o.ensemble.begin(), o.ensemble.end(), 0), o.ensemble.end());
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

bool all_finite(const std::vector<double>& v) {
  for (const double x : v)
    if (!std::isfinite(x)) return false;
  return true;
}

// Seconds of timed steps, minimum step count and warm-up steps for N particles. With a skin the stored list
// is rebuilt only every few tens of steps (about 3 rebuilds per 100 steps here), so each loop runs at least
// 100 steps: the mean then includes the rebuilds in about their true proportion (a few fall into the loop).
struct Budget {
  double min_time;
  std::int64_t min_steps;
  int warmup;
};
Budget budget_for(int n, double skin, const Options& opt) {
  Budget b;
  b.min_time = opt.min_time >= 0 ? opt.min_time : (opt.quick ? 0.02 : (n <= 10000 ? 1.0 : 2.0));
  b.min_steps = opt.quick ? 2 : (skin > 0 ? 100 : 10);
  b.warmup = opt.quick ? 1 : 5;
  return b;
}

CaseResult run_case(int n_per_side, double skin, const std::string& pair_list, const Options& opt) {
  CaseResult r;
  r.n_per_side = n_per_side;
  r.skin = skin;
  r.name = n_per_side == 10 ? "default" : "cell" + std::to_string(n_per_side);
  const sph::Config config = bench_config(n_per_side, skin, pair_list);
  r.half = sph::uses_half_list(config, kHostExec);
  r.effective_skin = sph::effective_neighbor_skin(config);
  sph::Simulation<Exec> sim = sheared_simulation(config);
  r.n = sim.n_particles();
  const Budget bud = budget_for(r.n, r.effective_skin, opt);

  // 1. The steps as a run takes them, no timer: on the host step() after step() (each ends with a fence); where
  // the steps are device-resident, Ensemble::advance over kRunStretch steps (a run's default sample_every),
  // whose time is shared out over its steps.
  sph::Ensemble<Exec>& engine = sim.ensemble();
  const int stretch = engine.resident_steps_apply() ? kRunStretch : 1;
  auto steps = [&] {
    if (stretch == 1) {
      sim.step();
    } else {
      engine.advance({engine.step_count(0) + stretch});
    }
  };
  for (int k = 0; k < bud.warmup; k += stretch) steps();
  std::vector<double> per_step;
  const OtherLoad others;
  const std::int64_t builds0 = sim.list_builds();
  const auto t_start = Clock::now();
  while (static_cast<std::int64_t>(per_step.size()) < bud.min_steps || seconds_since(t_start) < bud.min_time) {
    const auto t0 = Clock::now();
    steps();
    per_step.insert(per_step.end(), stretch, seconds_since(t0) / stretch);
  }
  const double total = seconds_since(t_start);
  r.builds = sim.list_builds() - builds0;
  r.steps = static_cast<std::int64_t>(per_step.size());
  r.us_per_step = 1e6 * total / static_cast<double>(r.steps);
  std::vector<double> sorted = per_step;
  std::sort(sorted.begin(), sorted.end());
  r.us_per_step_median = 1e6 * sorted[sorted.size() / 2];
  r.steps_per_second = 1e6 / r.us_per_step;
  r.particle_steps_per_second = r.steps_per_second * r.n;

  // 2. The same step() with its phases fenced and timed (StepTimer), continuing from the current state.
  sph::StepTimer timer;
  sim.set_step_timer(&timer);
  const auto t_timed = Clock::now();
  while (timer.steps < bud.min_steps || seconds_since(t_timed) < bud.min_time) sim.step();
  const double timed_total = seconds_since(t_timed);
  sim.set_step_timer(nullptr);
  r.others_cpu = others.fraction();
  r.timed_steps = timer.steps;
  r.timed_us_per_step = 1e6 * timed_total / static_cast<double>(timer.steps);
  r.kernels = KernelTimes::from(timer);
  r.rebuilds = timer.rebuilds;
  r.geometry = sim.keeps_pair_geometry();

  const sph::LeesEdwardsBox box{sim.derived().L, sim.offset(), sim.config().shear.shear_rate * sim.derived().L};
  r.pairs = exact_pairs(sim.positions(), box, sim.params().cutoff());
  r.flop_per_step = flops_per_step(r.n, r.pairs, r.half);
  r.gflops = r.flop_per_step / (r.us_per_step * 1e-6) * 1e-9;
  r.finite = all_finite(sim.densities()) && all_finite(sim.positions());
  return r;
}

// K members of the 1000-particle benchmark state (member k perturbed with seed kSeed + k; member 0 is the
// state of the single-member case), advanced together by Ensemble::step().
EnsembleResult run_ensemble(int members, double skin, const Options& opt) {
  EnsembleResult r;
  r.members = members;
  r.skin = skin;
  const int n_per_side = 10;
  const sph::Config config = bench_config(n_per_side, skin, opt.pair_lists.front());
  sph::Ensemble<Exec> ens(std::vector<sph::Config>(members, config), sph::Boundary::LeesEdwards, Exec(),
                          sph::engine_options_from_environment());
  for (int k = 0; k < members; ++k) {
    sph::Simulation<Exec> sim = sheared_simulation(config, kSeed + static_cast<std::uint64_t>(k));
    ens.set_state(k, sim.positions(), sim.velocities());
    ens.set_step(k, sim.step_count());
  }
  ens.prepare();
  r.n = ens.particles_per_member();
  r.geometry = ens.keeps_pair_geometry();
  const Budget bud = budget_for(r.n, sph::effective_neighbor_skin(config), opt);
  // As in run_case: device-resident stretches of kRunStretch steps where they apply.
  const int stretch = ens.resident_steps_apply() ? kRunStretch : 1;
  auto steps = [&] {
    if (stretch == 1) {
      ens.step();
      return;
    }
    std::vector<std::int64_t> target;
    for (int k = 0; k < members; ++k) target.push_back(ens.step_count(k) + stretch);
    ens.advance(target);
  };
  for (int k = 0; k < bud.warmup; k += stretch) steps();
  auto builds = [&] {
    std::int64_t b = 0;
    for (int k = 0; k < members; ++k) b += ens.list_builds(k);
    return b;
  };
  const std::int64_t builds0 = builds();
  std::vector<double> per_step;
  const OtherLoad others;
  const auto t_start = Clock::now();
  while (static_cast<std::int64_t>(per_step.size()) < bud.min_steps || seconds_since(t_start) < bud.min_time) {
    const auto t0 = Clock::now();
    steps();  // ends with a fence
    per_step.insert(per_step.end(), stretch, seconds_since(t0) / stretch);
  }
  const double total = seconds_since(t_start);
  r.others_cpu = others.fraction();
  r.builds = builds() - builds0;
  r.steps = static_cast<std::int64_t>(per_step.size());
  r.us_per_step = 1e6 * total / static_cast<double>(r.steps);
  std::sort(per_step.begin(), per_step.end());
  r.us_per_step_median = 1e6 * per_step[per_step.size() / 2];
  r.member_steps_per_second = members * 1e6 / r.us_per_step;
  r.particle_steps_per_second = r.member_steps_per_second * r.n;
  for (int k = 0; k < members; ++k) r.finite = r.finite && all_finite(ens.densities(k)) && all_finite(ens.positions(k));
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
  sph::restart_with_short_spin_waits(argv);  // as the sphshear program runs (openmp_wait.hpp)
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
  sph::KokkosArguments args(argc, argv);  // --kokkos-threads=N or --kokkos-num-threads=N, on any Kokkos
  Kokkos::ScopeGuard guard(args.argc(), args.argv());
  Options opt;
  if (!parse_args(args.argc(), args.argv(), opt)) return 2;

  const Machine m = detect_machine();
  const int threads = Exec().concurrency();
  const std::string load = load_average();
  const double measured_mhz = m.on_host && !opt.quick ? measure_clock_mhz() : 0.0;
  const std::vector<CpuSpeed> cpu_speeds = cpu_step_speeds(opt.quick ? 1 : 3);
  const int peak_cores = std::min(threads, m.physical_cores);
  const double peak_threads = m.on_host ? m.peak_gflops(peak_cores) : 0.0;
  const double peak_machine = m.peak_gflops(m.physical_cores);

  std::vector<CaseResult> results;
  for (const int n : opt.n_per_side)
    for (const double skin : opt.skins)
      for (const std::string& pl : opt.pair_lists) results.push_back(run_case(n, skin, pl, opt));
  std::vector<EnsembleResult> ensembles;
  for (const int k : opt.ensemble) ensembles.push_back(run_ensemble(k, opt.skins.front(), opt));
  const std::string load_end = load_average();
  const std::vector<CpuSpeed> cpu_speeds_end = cpu_step_speeds(opt.quick ? 1 : 3);

  // ---- Tables ----
  std::printf("bench_step: Simulation<%s>::step(), %d thread%s, Kokkos %s, %s\n", Exec::name(), threads,
              threads == 1 ? "" : "s", sph::kokkos_version_string().c_str(), sph::utc_now().c_str());
  std::printf("machine: %s, nproc %d, %d cores, %.0f MHz (/proc/cpuinfo)%s, load average %s at the start, %s at the "
              "end\n",
              m.cpu_model.c_str(), m.logical_cpus, m.physical_cores, m.mhz,
              measured_mhz > 0 ? (", " + std::to_string(static_cast<int>(std::lround(measured_mhz))) + " MHz measured").c_str()
                               : "",
              load.c_str(), load_end.c_str());
  std::printf("peak (DP): %d cores x %.3f GHz x %d FLOP/cycle (%s) = %.1f GFLOP/s; for the %d core%s used: %.1f GFLOP/s"
              "%s\n",
              m.physical_cores, m.mhz * 1e-3, m.dp_flop_per_cycle, m.isa.c_str(), peak_machine, peak_cores,
              peak_cores == 1 ? "" : "s", peak_threads, m.on_host ? "" : " (not comparable: device execution space)");
  std::printf("compiled for: %s\n", compiled_isa().c_str());
  std::printf("OpenMP threads wait: %s\n", sph::openmp_wait_description().c_str());
  bool uneven = false;
  for (const auto* speeds : {&cpu_speeds, &cpu_speeds_end}) {
    if (speeds->empty()) continue;
    double fastest = 0.0, slowest = 0.0;
    for (const CpuSpeed& c : *speeds) {
      if (fastest == 0.0 || c.us_per_step < fastest) fastest = c.us_per_step;
      if (c.us_per_step > slowest) slowest = c.us_per_step;
    }
    uneven = uneven || fastest < 0.9 * slowest;
    std::printf("CPU speeds at the %s (default step on the Serial backend, one CPU at a time, us/step):",
                speeds == &cpu_speeds ? "start" : "end");
    for (const CpuSpeed& c : *speeds) std::printf(" cpu%d %.1f", c.cpu, c.us_per_step);
    std::printf(" (fastest / slowest %.2f)\n", fastest / slowest);
  }
  if (uneven)
    std::printf("warning: the CPUs differed in speed by more than 10 %%: threaded figures are bound by the slowest,\n"
                "         and 1-thread ones depend on where the thread ran\n");
  std::printf("state: sc lattice h = s, perturbed +-0.2 s (no packing), streaming velocity, Lees-Edwards offset 0.37 L\n\n");
  std::printf("%-22s %8s %6s %10s %10s %9s %14s %10s %9s %8s %7s %8s\n", "case", "N", "steps", "us/step", "median",
              "steps/s", "particle-st/s", "pairs/step", "rebuild%", "GFLOP/s", "%peak", "others%");
  for (const auto& r : results)
    std::printf("%-22s %8d %6lld %10.1f %10.1f %9.1f %14.4g %10lld %9.1f %8.2f %7.2f %8.1f\n", r.label().c_str(), r.n,
                static_cast<long long>(r.steps), r.us_per_step, r.us_per_step_median, r.steps_per_second,
                r.particle_steps_per_second, static_cast<long long>(r.pairs), r.rebuilds_per_100_steps(), r.gflops,
                peak_threads > 0 ? 100.0 * r.gflops / peak_threads : 0.0, 100.0 * r.others_cpu);
  const char* geometry_env = std::getenv("SPHSHEAR_PAIR_GEOMETRY");
  std::printf("pair geometry kept by the exact list (SPHSHEAR_PAIR_GEOMETRY=%s):", geometry_env ? geometry_env : "auto");
  for (const auto& r : results) std::printf(" %s %s;", r.label().c_str(), r.geometry ? "yes" : "no");
  std::printf("\n");
  std::printf("(skin: run.neighbor_skin in h, 0 = list rebuilt every step; rebuild%%: rebuilds of the stored list per 100 "
              "steps; pairs/step: exact list within 2h;\n others%%: share of the machine used by other processes while "
              "the case ran; above a few %% the figures are low)\n");

  std::printf("\nshare of each phase of step() (StepTimer: the same step() with each phase fenced, as a launch per phase; "
              "us/step and %% of the phase sum)\n");
  std::printf("%-22s", "case");
  for (const auto& k : results.front().kernels.names) std::printf(" %18s", k.c_str());
  std::printf(" %9s %9s %9s %11s\n", "phases", "fenced", "step()", "us/rebuild");
  for (const auto& r : results) {
    std::printf("%-22s", r.label().c_str());
    for (std::size_t g = 0; g < r.kernels.t.size(); ++g) {
      char cell[40];
      std::snprintf(cell, sizeof cell, "%.1f (%.1f%%)", 1e6 * r.kernels.t[g],
                    r.kernels.total() > 0 ? 100.0 * r.kernels.t[g] / r.kernels.total() : 0.0);
      std::printf(" %18s", cell);
    }
    char per_rebuild[32] = "-";  // no rebuild in the timed loop
    if (r.rebuilds > 0) std::snprintf(per_rebuild, sizeof per_rebuild, "%.1f", r.us_per_rebuild());
    std::printf(" %9.1f %9.1f %9.1f %11s\n", 1e6 * r.kernels.total(), r.timed_us_per_step, r.us_per_step, per_rebuild);
  }
  std::printf("(phases: sum of the phases; fenced: wall time per step of the timed loop, the rest being host work between\n"
              " the phases; step(): the plain loop above. rebuild is the cell list and stored-list build, averaged over\n"
              " all steps, and us/rebuild the same per rebuild; kick_drift includes the rebuild test (one launch),\n"
              " so displacement stays 0;\n"
              " density includes the predictor, forces the final kick)\n");

  std::printf("\nuseful FLOP per directed pair (full list): density %.0f, forces %.0f; per pair of a half list: density "
              "%.0f, forces %.0f; per particle: %.0f (density and EOS %.0f, force "
              "prefactor %.0f, integration %.0f = kick_drift %.0f + predictor %.0f + kick %.0f)\n",
              kFlopDensityPair, kFlopForcePair, kFlopDensityHalfPair, kFlopForceHalfPair, kFlopDensityParticle + kFlopForceParticle + kFlopIntegrateParticle,
              kFlopDensityParticle, kFlopForceParticle, kFlopIntegrateParticle, kFlopKickDriftParticle,
              kFlopPredictorParticle, kFlopKickParticle);
  std::printf("phase rates (fenced):");
  for (const auto& r : results) {
    const double density_pairs = r.half ? 0.5 * r.pairs * kFlopDensityHalfPair : r.pairs * kFlopDensityPair;
    const double force_pairs = r.half ? 0.5 * r.pairs * kFlopForceHalfPair : r.pairs * kFlopForcePair;
    std::printf("  %s: density %.2f GFLOP/s, forces %.2f GFLOP/s;", r.label().c_str(),
                (density_pairs + r.n * (kFlopDensityParticle + kFlopPredictorParticle)) / r.kernels.of("density") * 1e-9,
                (force_pairs + r.n * (kFlopForceParticle + kFlopKickParticle)) / r.kernels.of("forces") * 1e-9);
  }
  std::printf("\n");

  if (!ensembles.empty()) {
    std::printf("\nEnsemble<%s>::step(): K members of the default case (N = %d each, skin %s, member k perturbed with "
                "seed %llu + k)\n",
                Exec::name(), ensembles.front().n, skin_string(ensembles.front().skin).c_str(),
                static_cast<unsigned long long>(kSeed));
    std::printf("%4s %6s %12s %10s %15s %16s %10s %9s %8s %5s\n", "K", "steps", "us/ens.step", "median", "member-steps/s",
                "particle-steps/s", "vs K=1", "rebuild%", "others%", "geom");
    double base = 0.0;
    for (const auto& e : ensembles)
      if (e.members == 1) base = e.particle_steps_per_second;
    for (const auto& e : ensembles) {
      char rel[16] = "-";
      if (base > 0) std::snprintf(rel, sizeof rel, "%.2fx", e.particle_steps_per_second / base);
      std::printf("%4d %6lld %12.1f %10.1f %15.4g %16.4g %10s %9.1f %8.1f %5s\n", e.members, static_cast<long long>(e.steps),
                  e.us_per_step, e.us_per_step_median, e.member_steps_per_second, e.particle_steps_per_second, rel,
                  e.rebuilds_per_100_member_steps(), 100.0 * e.others_cpu, e.geometry ? "yes" : "no");
    }
    std::printf("(us/ens.step: one Ensemble::step() advancing all K members; rebuild%%: member list builds per 100 "
                "member-steps; geom: the exact lists keep the pair geometry)\n");
  }

  int status = 0;
  for (const auto& r : results)
    if (!r.finite) {
      std::fprintf(stderr, "bench_step: non-finite state after the timed steps for %s\n", r.label().c_str());
      status = 1;
    }
  for (const auto& e : ensembles)
    if (!e.finite) {
      std::fprintf(stderr, "bench_step: non-finite state after the timed ensemble steps for K = %d\n", e.members);
      status = 1;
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
        << "    \"openmp_wait\": " << json_string(sph::openmp_wait_description()) << ",\n"
        << "    \"dp_flop_per_cycle_per_core\": " << m.dp_flop_per_cycle << ",\n"
        << "    \"peak_gflops_machine\": " << json_number(peak_machine) << ",\n"
        << "    \"peak_gflops_threads\": " << json_number(m.on_host ? peak_threads : NAN) << ",\n"
        << "    \"cpu_us_per_step_at_start\": {";
  for (std::size_t c = 0; c < cpu_speeds.size(); ++c)
    out << (c ? ", " : "") << "\"cpu" << cpu_speeds[c].cpu << "\": " << json_number(cpu_speeds[c].us_per_step);
  out << "},\n    \"cpu_us_per_step_at_end\": {";
  for (std::size_t c = 0; c < cpu_speeds_end.size(); ++c)
    out << (c ? ", " : "") << "\"cpu" << cpu_speeds_end[c].cpu << "\": " << json_number(cpu_speeds_end[c].us_per_step);
  out << "},\n"
        << "    \"load_average_at_start\": " << json_string(load) << ",\n"
        << "    \"load_average_at_end\": " << json_string(load_end) << ",\n"
        << "    \"quick\": " << (opt.quick ? "true" : "false") << ",\n"
        << "    \"default_skin\": " << json_number(sph::default_config().run.neighbor_skin) << ",\n"
        << "    \"flop_per_pair\": {\"density\": " << kFlopDensityPair << ", \"forces\": " << kFlopForcePair << "},\n"
        << "    \"flop_per_particle\": {\"density\": " << kFlopDensityParticle << ", \"forces\": " << kFlopForceParticle
        << ", \"integrate\": " << kFlopIntegrateParticle << ", \"kick_drift\": " << kFlopKickDriftParticle
        << ", \"predictor\": " << kFlopPredictorParticle << ", \"kick\": " << kFlopKickParticle << "}\n  },\n  \"cases\": [\n";
    for (std::size_t c = 0; c < results.size(); ++c) {
      const auto& r = results[c];
      out << "    {\"name\": " << json_string(r.name) << ", \"label\": " << json_string(r.label())
          << ", \"pair_list\": " << json_string(r.half ? "half" : "full")
          << ", \"pair_geometry_kept\": " << (r.geometry ? "true" : "false")
          << ", \"skin\": " << json_number(r.skin) << ", \"effective_skin\": " << json_number(r.effective_skin)
          << ", \"n_per_side\": " << r.n_per_side << ", \"n_particles\": " << r.n
          << ", \"steps\": " << r.steps << ", \"us_per_step\": " << json_number(r.us_per_step)
          << ", \"us_per_step_median\": " << json_number(r.us_per_step_median)
          << ", \"steps_per_second\": " << json_number(r.steps_per_second)
          << ", \"particle_steps_per_second\": " << json_number(r.particle_steps_per_second)
          << ", \"list_builds\": " << r.builds
          << ",\n     \"pairs_per_step\": " << r.pairs << ", \"flop_per_step\": " << json_number(r.flop_per_step)
          << ", \"gflops\": " << json_number(r.gflops)
          << ", \"fraction_of_peak\": " << json_number(peak_threads > 0 ? r.gflops / peak_threads : NAN)
          << ", \"timed_steps\": " << r.timed_steps
          << ", \"timed_us_per_step\": " << json_number(r.timed_us_per_step)
          << ", \"phases_us_per_step\": " << json_number(1e6 * r.kernels.total())
          << ", \"rebuilds\": " << r.rebuilds
          << ", \"rebuilds_per_100_steps\": " << json_number(r.rebuilds_per_100_steps())
          << ", \"us_per_rebuild\": " << json_number(r.us_per_rebuild())
          << ", \"others_cpu\": " << json_number(r.others_cpu) << ",\n     \"kernels_us_per_step\": {";
      for (std::size_t g = 0; g < r.kernels.t.size(); ++g)
        out << (g ? ", " : "") << json_string(r.kernels.names[g]) << ": " << json_number(1e6 * r.kernels.t[g]);
      out << "}}" << (c + 1 < results.size() ? "," : "") << "\n";
    }
    out << "  ],\n  \"ensemble\": [\n";
    for (std::size_t c = 0; c < ensembles.size(); ++c) {
      const auto& e = ensembles[c];
      out << "    {\"members\": " << e.members << ", \"n_particles_per_member\": " << e.n
          << ", \"skin\": " << json_number(e.skin) << ", \"pair_geometry_kept\": " << (e.geometry ? "true" : "false")
          << ", \"steps\": " << e.steps
          << ", \"us_per_step\": " << json_number(e.us_per_step)
          << ", \"us_per_step_median\": " << json_number(e.us_per_step_median)
          << ", \"member_steps_per_second\": " << json_number(e.member_steps_per_second)
          << ", \"particle_steps_per_second\": " << json_number(e.particle_steps_per_second)
          << ", \"list_builds\": " << e.builds
          << ", \"rebuilds_per_100_member_steps\": " << json_number(e.rebuilds_per_100_member_steps())
          << ", \"others_cpu\": " << json_number(e.others_cpu) << "}" << (c + 1 < ensembles.size() ? "," : "") << "\n";
    }
    out << "  ]\n}\n";
  }
  return status;
}
