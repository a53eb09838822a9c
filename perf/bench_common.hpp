// Shared by the benchmarks of perf/: the sheared benchmark state, the floating-point operation counts of the
// pair and particle loops (docs/performance.md explains each count), and the machine's peak rate.
#pragma once

#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <type_traits>
#include <utility>
#include <vector>

#include <sched.h>
#include <sys/resource.h>
#include <unistd.h>

#include <Kokkos_Core.hpp>

#include "cell_list.hpp"
#include "io/config.hpp"
#include "pair_geometry.hpp"
#include "app/engine_environment.hpp"
#include "engine/simulation.hpp"
#include "sph_params.hpp"
#include "io/text_util.hpp"
#include "types.hpp"

namespace sphbench {

using Exec = Kokkos::DefaultExecutionSpace;
using Mem = Exec::memory_space;
using Clock = std::chrono::steady_clock;

inline double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

// ---- The benchmark state ---------------------------------------------------------------------------
// Every benchmark runs on the simple cubic lattice of the paper's density (spacing s, h = s, the default
// physics of inputs/default.toml), perturbed by a seeded uniform displacement of +-0.2 s per component (no
// packing), with the streaming velocity shear_rate x e_z and the Lees–Edwards offset at 0.37 L.
constexpr double kPerturbation = 0.2;
constexpr std::uint64_t kSeed = 12345;
constexpr double kOffsetFraction = 0.37;

inline sph::Config bench_config(int n_per_side) {
  sph::Config c = sph::default_config();
  c.particles.n_per_side = n_per_side;
  return c;
}
// The same with run.neighbor_skin = skin (in units of h; 0: the neighbour list is rebuilt every step) and
// run.pair_list = pair_list.
inline sph::Config bench_config(int n_per_side, double skin, const std::string& pair_list = "auto") {
  sph::Config c = bench_config(n_per_side);
  c.run.neighbor_skin = skin;
  c.run.pair_list = pair_list;
  return c;
}
// Whether the benchmarks' execution space is the host (run.pair_list = "auto" resolves with it).
constexpr bool kHostExec = std::is_same<Exec::memory_space, Kokkos::HostSpace>::value;

// Step count whose Lees–Edwards offset is (as close as the step allows to) kOffsetFraction L.
inline std::int64_t offset_step(const sph::Config& c, const sph::Derived& d) {
  return std::llround(kOffsetFraction / (c.shear.shear_rate * d.dt));
}

// A Simulation of config c in the sheared benchmark state (perturbed with `seed`), prepared (lists, density
// and accelerations computed).
inline sph::Simulation<Exec> sheared_simulation(const sph::Config& c, std::uint64_t seed = kSeed) {
  sph::Simulation<Exec> sim(c, sph::Boundary::LeesEdwards, Exec(), sph::engine_options_from_environment());
  sim.perturb(kPerturbation, seed);
  sim.set_streaming_velocity();
  sim.set_step(offset_step(c, sim.derived()));
  sim.prepare();
  return sim;
}
inline sph::Simulation<Exec> sheared_simulation(int n_per_side) { return sheared_simulation(bench_config(n_per_side)); }
inline sph::Simulation<Exec> sheared_simulation(int n_per_side, double skin, std::uint64_t seed = kSeed) {
  return sheared_simulation(bench_config(n_per_side, skin), seed);
}

// Host data (n x 3 row-major or n) -> a View of the default memory space, whatever its layout.
inline sph::VectorView<Mem> to_vector_view(const std::string& label, const std::vector<double>& data) {
  const int n = static_cast<int>(data.size() / 3);
  sph::VectorView<Mem> view(label, n);
  auto host = Kokkos::create_mirror_view(view);
  for (int i = 0; i < n; ++i)
    for (int a = 0; a < 3; ++a) host(i, a) = data[3 * static_cast<std::size_t>(i) + a];
  Kokkos::deep_copy(view, host);
  return view;
}
inline sph::ScalarView<Mem> to_scalar_view(const std::string& label, const std::vector<double>& data) {
  sph::ScalarView<Mem> view(label, data.size());
  auto host = Kokkos::create_mirror_view(view);
  for (std::size_t i = 0; i < data.size(); ++i) host(i) = data[i];
  Kokkos::deep_copy(view, host);
  return view;
}

// Number of directed pairs in the list (each pair i-j appears in row i and in row j): the pair count of
// one pass of the density, force or stress loop.
inline std::int64_t count_pairs(const sph::NeighborList<Mem>& list) {
  const auto counts = list.counts;
  std::int64_t total = 0;
  Kokkos::parallel_reduce(
      "sphbench::count_pairs", Kokkos::RangePolicy<Exec>(0, static_cast<int>(counts.extent(0))),
      KOKKOS_LAMBDA(const int i, std::int64_t& sum) { sum += counts(i); }, total);
  return total;
}

// Directed pairs within `cutoff` of host positions (n x 3) in `box`: the exact list that step() filters from
// its stored list holds exactly these (built here directly through a cell list of range `cutoff`).
template <class Box>
std::int64_t exact_pairs(const std::vector<double>& x, const Box& box, double cutoff) {
  const Exec exec;
  const sph::VectorView<Mem> xv = to_vector_view("sphbench::pairs_x", x);
  sph::CellList<Mem> cells;
  sph::NeighborList<Mem> list;
  sph::build_cell_list(exec, box.L, cutoff, xv, cells);
  sph::build_neighbor_list(exec, box, cutoff, xv, cells, list);
  exec.fence();
  return count_pairs(list);
}

// Number of candidates the cell stencil hands to the neighbour-list distance test (one pass): its whole
// block (full list) or its forward half (half list, half_shell).
template <class Box>
std::int64_t count_candidates(const sph::CellList<Mem>& cells, const Box& box, int n, const bool half_shell = false) {
  const sph::CellList<Mem> cl = cells;
  const double shift = box.seam_shift(), L = box.L;
  std::int64_t total = 0;
  if (cl.reach == 0) return static_cast<std::int64_t>(n) * (n - 1);
  Kokkos::parallel_reduce(
      "sphbench::count_candidates", Kokkos::RangePolicy<Exec>(0, n),
      KOKKOS_LAMBDA(const int i, std::int64_t& sum) {
        std::int64_t local = 0;  // one member: global index = local index
        auto count = [&](int, double, double, double) { ++local; };
        if (half_shell)
          sph::for_each_candidate<true>(cl, 0, i, L, shift, count);
        else
          sph::for_each_candidate<false>(cl, 0, i, L, shift, count);
        sum += local;
      },
      total);
  return total;
}

// ---- Floating-point operations (docs/performance.md, "FLOP counts") -----------------------------------
// Counted from kernels/*.hpp as written: +, -, *, / and sqrt are one operation each (pow as one); compares,
// min/max, floor and the conditional whole-box corrections of wrap_difference (taken only by the few pairs
// that straddle a face) are not counted; loop invariants (1/h, m^2, eps h^2, dt/2, 1/m) count 0 and the
// i-only terms of a pair loop are counted once per particle. The compiled code may do more (it does the same
// work at every pair), never less.
constexpr double kFlopDensityPair = 27;       // d (3), images (4), r^2 (5), sqrt (1), W (13), sum (1)
constexpr double kFlopDensityParticle = 17;   // rho = m sum (1), P = B E_7(delta) (13: delta = (rho - rho0)/rho0
                                              // 2, two squaring steps with an increment 2 x 5, x B 1; gamma = 7
                                              // of the default input), P/rho^2 (2), 1/rho (1)
constexpr double kFlopPredictorParticle = 6;  // v~ = v + a dt/2 (3 x 2), in the density launch of step()
constexpr double kFlopForcePair = 54;         // d, dv (6), images (6), r^2 (5), sqrt (1), reg = r^2 + eps h^2
                                              // (1), c = 1/(r reg) (2), grad W factor g (13), v.r (5), pressure
                                              // term (3), viscous term (5), pot + diss (1), accumulate c d (6)
constexpr double kFlopForceParticle = 4;      // C (1/rho_i), C = m^2 eta0 xi / 2 (1, the i-only factor of the
                                              // viscous term), a = sum / m (3)
constexpr double kFlopKickParticle = 6;       // v = v_half + a dt/2 (3 x 2), in the force launch of step()
constexpr double kFlopKickDriftParticle = 22; // v_half = v + a dt/2 (6), x + v_half dt (6), x wrap count (2),
                                              // y and z wraps (4 + 4)
// The integrator's share of one step: kick_drift, the predictor in density and the kick in forces.
constexpr double kFlopIntegrateParticle = kFlopKickDriftParticle + kFlopPredictorParticle + kFlopKickParticle;
// reduce_state (a sample, not part of step()): the force pair up to pot and diss (47), f_pot and f_diss
// (6), two half outer products r (x) f (2 x 21) and the dissipation 0.5 diss (v.r) (3, v.r being the one of
// the pair terms); per particle the peculiar velocity (2), kinetic tensor (21), kinetic energy (7),
// momentum (6), sums of rho and P (2), internal energy (9) and the i-only viscous factor (1).
constexpr double kFlopStressPair = 98;
constexpr double kFlopStressParticle = 48;

// With a half list (run.pair_list) each pair is computed once and its share scattered to the partner: the
// pair counts above once per pair, plus the partner's additions (1 for the density, 3 for the force).
constexpr double kFlopDensityHalfPair = kFlopDensityPair + 1;
constexpr double kFlopForceHalfPair = kFlopForcePair + 3;

// Useful floating-point work of one step: density and force loops over the exact list's pairs (`pairs`
// directed pairs: each pair twice with a full list, computed once with a half list) plus the per-particle work
// (EOS and pair factors, force prefactor, integration). Neighbour search (rebuild, filter, displacement) is
// not counted as useful work.
inline double flops_per_step(std::int64_t n_particles, std::int64_t pairs, bool half = false) {
  const double pair_work = half ? 0.5 * static_cast<double>(pairs) * (kFlopDensityHalfPair + kFlopForceHalfPair)
                                : static_cast<double>(pairs) * (kFlopDensityPair + kFlopForcePair);
  return pair_work +
         static_cast<double>(n_particles) * (kFlopDensityParticle + kFlopForceParticle + kFlopIntegrateParticle);
}

// ---- Machine --------------------------------------------------------------------------------------
struct Machine {
  std::string cpu_model = "unknown";
  int logical_cpus = 1;    // nproc
  int physical_cores = 1;  // distinct (physical id, core id) pairs of /proc/cpuinfo, else logical_cpus
  double mhz = 0.0;        // "cpu MHz" of the first processor (the clock the kernel reports; no turbo)
  std::string isa = "unknown";
  int dp_flop_per_cycle = 0;  // per core, double precision, from the ISA flags (see docs/performance.md)
  bool on_host = true;        // the default execution space runs on the CPU
  double peak_gflops(int cores) const { return cores * mhz * 1e-3 * dp_flop_per_cycle; }
};

inline Machine detect_machine() {
  Machine m;
  const long online = sysconf(_SC_NPROCESSORS_ONLN);
  m.logical_cpus = online > 0 ? static_cast<int>(online) : 1;
  std::ifstream in("/proc/cpuinfo");
  std::string line, flags;
  std::set<std::pair<std::string, std::string>> cores;
  std::string physical_id;
  while (std::getline(in, line)) {
    const auto colon = line.find(':');
    if (colon == std::string::npos) continue;
    std::string key = line.substr(0, colon);
    while (!key.empty() && (key.back() == ' ' || key.back() == '\t')) key.pop_back();
    std::string value = line.substr(colon + 1);
    if (!value.empty() && value.front() == ' ') value.erase(0, 1);
    if (key == "model name" && m.cpu_model == "unknown") m.cpu_model = value;
    if (key == "cpu MHz" && m.mhz == 0.0) m.mhz = std::atof(value.c_str());
    if (key == "flags" && flags.empty()) flags = " " + value + " ";
    if (key == "physical id") physical_id = value;
    if (key == "core id") cores.insert({physical_id, value});
  }
  m.physical_cores = cores.empty() ? m.logical_cpus : static_cast<int>(cores.size());
  auto has = [&](const char* f) { return flags.find(std::string(" ") + f + " ") != std::string::npos; };
  if (has("avx512f")) {
    m.isa = "AVX-512F";
    m.dp_flop_per_cycle = 32;  // 2 x 512-bit FMA pipes x 8 doubles x 2
  } else if (has("avx2") && has("fma")) {
    m.isa = "AVX2+FMA";
    m.dp_flop_per_cycle = 16;  // 2 x 256-bit FMA pipes x 4 doubles x 2
  } else if (has("avx")) {
    m.isa = "AVX";
    m.dp_flop_per_cycle = 8;  // 256-bit add + 256-bit mul
  } else if (has("sse2")) {
    m.isa = "SSE2";
    m.dp_flop_per_cycle = 4;  // 128-bit add + 128-bit mul
  }
  m.on_host = Kokkos::SpaceAccessibility<Exec, Kokkos::HostSpace>::accessible;
  return m;
}

// The clock the cores actually run at, from a chain of dependent integer adds (one cycle each on every
// x86-64 core); 0 where it cannot be measured. Only a cross-check of the nominal "cpu MHz".
inline double measure_clock_mhz() {
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
  double best = 0.0;
  for (int rep = 0; rep < 5; ++rep) {
    std::uint64_t x = 0;
    const std::uint64_t loops = 20'000'000;  // x 16 adds
    const auto t0 = Clock::now();
    for (std::uint64_t k = 0; k < loops; ++k) {
      asm volatile(
          "add $1, %0\n\tadd $1, %0\n\tadd $1, %0\n\tadd $1, %0\n\t"
          "add $1, %0\n\tadd $1, %0\n\tadd $1, %0\n\tadd $1, %0\n\t"
          "add $1, %0\n\tadd $1, %0\n\tadd $1, %0\n\tadd $1, %0\n\t"
          "add $1, %0\n\tadd $1, %0\n\tadd $1, %0\n\tadd $1, %0"
          : "+r"(x));
    }
    const double s = seconds_since(t0);
    if (x != loops * 16) return 0.0;
    const double mhz = 16.0 * static_cast<double>(loops) / s * 1e-6;
    if (mhz > best) best = mhz;
  }
  return best;
#else
  return 0.0;
#endif
}

// The speed of each online CPU: the step of the default 1000-particle benchmark state on the Serial
// backend, with the calling thread pinned to each CPU in turn (CPUs it may not run on are left out) (best of `batches` batches of 20
// steps after 5 to warm up; the affinity is restored after). The virtual CPUs of a VM can differ when the
// host shares a core with other work: a 2-thread run is then bound by the slower one, and no `others%`
// shows it. Empty where it cannot be measured (no Serial backend, not Linux).
struct CpuSpeed {
  int cpu = 0;
  double us_per_step = 0.0;
};
inline std::vector<CpuSpeed> cpu_step_speeds(int batches) {
  std::vector<CpuSpeed> out;
#if defined(KOKKOS_ENABLE_SERIAL) && defined(__linux__)
  cpu_set_t original;
  if (sched_getaffinity(0, sizeof original, &original) != 0) return out;
  // Idle OpenMP workers spin for a while after a launch before they sleep: let them, so that none shares
  // the CPU being measured.
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  const sph::Config c = bench_config(10);
  sph::Simulation<Kokkos::Serial> sim(c, sph::Boundary::LeesEdwards);
  sim.perturb(kPerturbation, kSeed);
  sim.set_streaming_velocity();
  sim.set_step(offset_step(c, sim.derived()));
  sim.prepare();
  // Every online CPU, not only the calling thread's mask (OMP_PROC_BIND may have bound it to one).
  const long online = sysconf(_SC_NPROCESSORS_ONLN);
  for (int cpu = 0; cpu < online && cpu < CPU_SETSIZE; ++cpu) {
    cpu_set_t one;
    CPU_ZERO(&one);
    CPU_SET(cpu, &one);
    if (sched_setaffinity(0, sizeof one, &one) != 0) continue;
    for (int k = 0; k < 5; ++k) sim.step();
    double best = 0.0;
    for (int b = 0; b < batches; ++b) {
      const auto t0 = Clock::now();
      for (int k = 0; k < 20; ++k) sim.step();
      const double us = 1e6 * seconds_since(t0) / 20.0;
      if (b == 0 || us < best) best = us;
    }
    out.push_back(CpuSpeed{cpu, best});
  }
  sched_setaffinity(0, sizeof original, &original);
#else
  (void)batches;
#endif
  return out;
}

// How much of the machine other processes used while a measurement ran: the busy CPU time of the whole
// machine (/proc/stat) minus this process's own CPU time (getrusage), as a fraction of wall time x nproc.
// A few per cent is noise; more means other work competed with the benchmark and its figures are low.
class OtherLoad {
 public:
  OtherLoad() { restart(); }
  void restart() {
    wall0_ = Clock::now();
    busy0_ = machine_busy_seconds();
    self0_ = self_seconds();
  }
  double fraction() const {
    const double wall = seconds_since(wall0_);
    const double busy = machine_busy_seconds() - busy0_;
    const double self = self_seconds() - self0_;
    const long ncpu = sysconf(_SC_NPROCESSORS_ONLN);
    if (busy0_ < 0 || wall <= 0 || ncpu <= 0) return NAN;
    const double f = (busy - self) / (wall * static_cast<double>(ncpu));
    return f < 0 ? 0.0 : f;
  }

 private:
  static double machine_busy_seconds() {
    std::ifstream in("/proc/stat");
    std::string cpu;
    double v[8] = {0, 0, 0, 0, 0, 0, 0, 0};  // user nice system idle iowait irq softirq steal
    if (!(in >> cpu) || cpu != "cpu") return -1.0;
    for (double& x : v) in >> x;
    const long hz = sysconf(_SC_CLK_TCK);
    return (v[0] + v[1] + v[2] + v[5] + v[6] + v[7]) / static_cast<double>(hz > 0 ? hz : 100);
  }
  static double self_seconds() {
    rusage u{};
    getrusage(RUSAGE_SELF, &u);
    return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
           1e-6 * static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
  }
  Clock::time_point wall0_;
  double busy0_ = 0, self0_ = 0;
};

inline std::string load_average() {
  std::ifstream in("/proc/loadavg");
  std::string a, b, c;
  if (!(in >> a >> b >> c)) return "unknown";
  return a + " " + b + " " + c;
}

// JSON string literal.
inline std::string json_string(const std::string& s) {
  std::string out = "\"";
  for (const char ch : s) {
    switch (ch) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\t': out += "\\t"; break;
      default:
        if (static_cast<unsigned char>(ch) < 0x20) {
          char buf[8];
          std::snprintf(buf, sizeof buf, "\\u%04x", static_cast<unsigned>(static_cast<unsigned char>(ch)));
          out += buf;
        } else {
          out += ch;
        }
    }
  }
  return out + "\"";
}
inline std::string json_number(double v) {
  if (!std::isfinite(v)) return "null";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

}  // namespace sphbench
