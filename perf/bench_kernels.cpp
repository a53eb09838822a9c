// Per-kernel benchmarks (Google Benchmark) of the operators of one step, plus the stress reduction of a
// sample, on the sheared benchmark state of bench_common.hpp at N = 1e3, 1.25e5 and 1e6 particles:
//
//   cell_list      build_cell_list (binning, offsets, fill, per-cell sort)
//   neighbor_list  build_neighbor_list from that cell list (the stencil's candidates, distance test)
//   density        compute_density (summation density and Tait pressure)
//   forces         compute_accelerations (pressure + Cleary viscous pair forces)
//   stress         reduce_state (the per-sample stress and energy sums; not part of step())
//   integrate      the integrator's share of one step: kick, drift_and_remap, kick (predictor), kick
//
// Each iteration is timed by hand around the kernel and a fence of the execution space (manual time).
// Counters: items_per_second = particles per second, pairs_per_second = neighbour-list entries per second
// (directed pairs: the full list holds each pair twice, and each kernel pass visits both), flop_per_second =
// the operation counts of bench_common.hpp per second. reference_triad is a STREAM-like triad
// a = b + s c over 1e7 doubles (bytes_per_second counts 24 bytes per element), the memory bandwidth that
// docs/performance.md compares the kernels with; reference_divsd and reference_sqrtsd the issue rate of one
// core's scalar divide and square root (ops_per_second). others_cpu is the share of the machine that other processes
// used during the benchmark (bench_common.hpp, OtherLoad): above a few per cent the figures are low.
//
//   bench_kernels [--kokkos-threads=N] [Google Benchmark flags, e.g. --benchmark_filter=/1000$]
#include <cmath>
#include <cstdint>
#include <map>
#include <memory>
#include <string>

#include <benchmark/benchmark.h>
#include <Kokkos_Core.hpp>

#include "bench_common.hpp"
#include "density.hpp"
#include "forces.hpp"
#include "integrate.hpp"
#include "stress.hpp"

namespace sphbench {

// The state of one size, built once (outside any timing) and shared by all kernels of that size.
struct KernelState {
  int n_per_side = 0;
  int n = 0;
  sph::Derived derived{};
  sph::SPHParams params{};
  double shear_rate = 0.0;
  double cutoff = 0.0;
  sph::LeesEdwardsBox box{};
  sph::VectorView<Mem> x, v, a;
  sph::ScalarView<Mem> rho, p;
  sph::CellList<Mem> cells;
  sph::NeighborList<Mem> list;
  // The integration benchmark moves particles: it works on copies of x and v.
  sph::VectorView<Mem> x_int, v_int, v_pred;
  std::int64_t pairs = 0;       // directed pairs in the list
  std::int64_t candidates = 0;  // candidates the stencil hands to the distance test
};

std::map<int, std::unique_ptr<KernelState>>& state_cache() {
  static std::map<int, std::unique_ptr<KernelState>> cache;
  return cache;
}

KernelState& state_for(int n_particles) {
  auto& cache = state_cache();
  auto it = cache.find(n_particles);
  if (it != cache.end()) return *it->second;
  auto s = std::make_unique<KernelState>();
  s->n_per_side = static_cast<int>(std::lround(std::cbrt(static_cast<double>(n_particles))));
  {
    sph::Simulation<Exec> sim = sheared_simulation(s->n_per_side);
    s->n = sim.n_particles();
    s->derived = sim.derived();
    s->params = sim.params();
    s->shear_rate = sim.config().shear.shear_rate;
    s->cutoff = s->params.cutoff();
    s->box = sph::LeesEdwardsBox{s->derived.L, sim.offset(), s->shear_rate * s->derived.L};
    s->x = to_vector_view("sphbench::x", sim.positions());
    s->v = to_vector_view("sphbench::v", sim.velocities());
    s->a = to_vector_view("sphbench::a", sim.accelerations());
    s->rho = to_scalar_view("sphbench::rho", sim.densities());
    s->p = to_scalar_view("sphbench::p", sim.pressures());
  }
  Exec exec;
  sph::build_cell_list(exec, s->derived.L, s->cutoff, s->x, s->cells);
  sph::build_neighbor_list(exec, s->box, s->cutoff, s->x, s->cells, s->list);
  exec.fence();
  s->pairs = count_pairs(s->list);
  s->candidates = count_candidates(s->cells, s->box, s->n);
  s->x_int = sph::VectorView<Mem>("sphbench::x_int", s->n);
  s->v_int = sph::VectorView<Mem>("sphbench::v_int", s->n);
  s->v_pred = sph::VectorView<Mem>("sphbench::v_pred", s->n);
  Kokkos::deep_copy(s->x_int, s->x);
  Kokkos::deep_copy(s->v_int, s->v);
  return *cache.emplace(n_particles, std::move(s)).first->second;
}

// Times body() + fence per iteration (manual time).
template <class F>
void timed_loop(benchmark::State& st, F&& body) {
  const Exec exec;
  const OtherLoad others;
  for (auto _ : st) {
    const auto t0 = Clock::now();
    body();
    exec.fence();
    st.SetIterationTime(seconds_since(t0));
  }
  st.counters["others_cpu"] = others.fraction();
}

void set_counters(benchmark::State& st, const KernelState& s, std::int64_t pairs, double flop_per_call) {
  const double it = static_cast<double>(st.iterations());
  st.SetItemsProcessed(st.iterations() * s.n);
  st.counters["N"] = s.n;
  if (pairs > 0) {
    st.counters["pairs_per_second"] = benchmark::Counter(it * static_cast<double>(pairs), benchmark::Counter::kIsRate);
    st.counters["pairs_per_particle"] = static_cast<double>(pairs) / s.n;
  }
  if (flop_per_call > 0)
    st.counters["flop_per_second"] = benchmark::Counter(it * flop_per_call, benchmark::Counter::kIsRate);
}

void bm_cell_list(benchmark::State& st, int n) {
  KernelState& s = state_for(n);
  const Exec exec;
  timed_loop(st, [&] { sph::build_cell_list(exec, s.derived.L, s.cutoff, s.x, s.cells); });
  set_counters(st, s, 0, 0.0);
}

void bm_neighbor_list(benchmark::State& st, int n) {
  KernelState& s = state_for(n);
  const Exec exec;
  timed_loop(st, [&] { sph::build_neighbor_list(exec, s.box, s.cutoff, s.x, s.cells, s.list); });
  set_counters(st, s, s.pairs, 0.0);
  st.counters["candidates_per_second"] =
      benchmark::Counter(static_cast<double>(st.iterations()) * static_cast<double>(s.candidates), benchmark::Counter::kIsRate);
}

void bm_density(benchmark::State& st, int n) {
  KernelState& s = state_for(n);
  const Exec exec;
  timed_loop(st, [&] { sph::compute_density(exec, s.box, s.params, s.x, s.list, s.rho, s.p); });
  set_counters(st, s, s.pairs, static_cast<double>(s.pairs) * kFlopDensityPair + s.n * kFlopDensityParticle);
}

void bm_forces(benchmark::State& st, int n) {
  KernelState& s = state_for(n);
  const Exec exec;
  timed_loop(st, [&] { sph::compute_accelerations(exec, s.box, s.params, s.x, s.v, s.rho, s.p, s.list, s.a); });
  set_counters(st, s, s.pairs, static_cast<double>(s.pairs) * kFlopForcePair + s.n * kFlopForceParticle);
}

void bm_stress(benchmark::State& st, int n) {
  KernelState& s = state_for(n);
  const Exec exec;
  timed_loop(st, [&] {
    sph::StateSums sums = sph::reduce_state(exec, s.box, s.params, s.shear_rate, s.x, s.v, s.rho, s.p, s.list);
    benchmark::DoNotOptimize(sums);
  });
  set_counters(st, s, s.pairs, static_cast<double>(s.pairs) * kFlopStressPair + s.n * kFlopStressParticle);
}

void bm_integrate(benchmark::State& st, int n) {
  KernelState& s = state_for(n);
  const Exec exec;
  const double dt = s.derived.dt, half = 0.5 * dt;
  const sph::LeesEdwardsRemap remap{s.derived.L, s.box.offset, s.box.jump};
  // Forward and backward steps alternate (dt -> -dt), so the particles stay where the state put them
  // instead of being accelerated by the same a for the whole benchmark; the work is identical.
  double sign = 1.0;
  timed_loop(st, [&] {
    sph::kick(exec, s.v_int, s.v_int, s.a, sign * half);
    sph::drift_and_remap(exec, s.x_int, s.v_int, sign * dt, remap);
    sph::kick(exec, s.v_pred, s.v_int, s.a, sign * half);
    sph::kick(exec, s.v_int, s.v_int, s.a, sign * half);
    sign = -sign;
  });
  set_counters(st, s, 0, s.n * kFlopIntegrateParticle);
}

void triad(const sph::ScalarView<Mem>& a, const sph::ScalarView<Mem>& b, const sph::ScalarView<Mem>& c, double q) {
  Kokkos::parallel_for(
      "sphbench::triad", Kokkos::RangePolicy<Exec>(0, static_cast<int>(a.extent(0))),
      KOKKOS_LAMBDA(const int i) { a(i) = b(i) + q * c(i); });
}

void bm_triad(benchmark::State& st, int n) {
  sph::ScalarView<Mem> a("sphbench::triad_a", n), b("sphbench::triad_b", n), c("sphbench::triad_c", n);
  Kokkos::deep_copy(b, 1.0);
  Kokkos::deep_copy(c, 2.0);
  triad(a, b, c, 0.5);  // first touch outside the timing
  Kokkos::fence();
  timed_loop(st, [&] { triad(a, b, c, 0.5); });
  st.counters["bytes_per_second"] =
      benchmark::Counter(static_cast<double>(st.iterations()) * 24.0 * n, benchmark::Counter::kIsRate);
}

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
// Throughput of the scalar divide and square root of one core (the calling thread only): 8 independent
// chains, so the unit's issue rate and not its latency sets the time. The force pair needs 6 divsd and 1
// sqrtsd as compiled (docs/performance.md).
template <bool Sqrt>
void bm_scalar_unit(benchmark::State& st) {
  double a0 = 1.1, a1 = 1.2, a2 = 1.3, a3 = 1.4, a4 = 1.5, a5 = 1.6, a6 = 1.7, a7 = 1.8;
  const double b = Sqrt ? 2.0 : 1.0000001;
  constexpr long kLoops = 250000;
  for (auto _ : st) {
    const auto t0 = Clock::now();
    for (long k = 0; k < kLoops; ++k) {
      if constexpr (Sqrt) {
        asm volatile("sqrtsd %8, %0\n\tsqrtsd %8, %1\n\tsqrtsd %8, %2\n\tsqrtsd %8, %3\n\t"
                     "sqrtsd %8, %4\n\tsqrtsd %8, %5\n\tsqrtsd %8, %6\n\tsqrtsd %8, %7"
                     : "+x"(a0), "+x"(a1), "+x"(a2), "+x"(a3), "+x"(a4), "+x"(a5), "+x"(a6), "+x"(a7)
                     : "x"(b));
      } else {
        asm volatile("divsd %8, %0\n\tdivsd %8, %1\n\tdivsd %8, %2\n\tdivsd %8, %3\n\t"
                     "divsd %8, %4\n\tdivsd %8, %5\n\tdivsd %8, %6\n\tdivsd %8, %7"
                     : "+x"(a0), "+x"(a1), "+x"(a2), "+x"(a3), "+x"(a4), "+x"(a5), "+x"(a6), "+x"(a7)
                     : "x"(b));
      }
    }
    st.SetIterationTime(seconds_since(t0));
    if (!Sqrt) a0 = a1 = a2 = a3 = a4 = a5 = a6 = a7 = 1.5;  // keep the quotients normal
  }
  double sum = a0 + a1 + a2 + a3 + a4 + a5 + a6 + a7;
  benchmark::DoNotOptimize(sum);
  st.counters["ops_per_second"] =
      benchmark::Counter(static_cast<double>(st.iterations()) * 8.0 * kLoops, benchmark::Counter::kIsRate);
}
#endif

void register_all() {
  using Fn = void (*)(benchmark::State&, int);
  const std::pair<const char*, Fn> kernels[] = {
      {"cell_list", bm_cell_list}, {"neighbor_list", bm_neighbor_list}, {"density", bm_density},
      {"forces", bm_forces},       {"stress", bm_stress},               {"integrate", bm_integrate}};
  const int sizes[] = {1000, 125000, 1000000};
  for (const auto& [name, fn] : kernels)
    for (const int n : sizes)
      benchmark::RegisterBenchmark((std::string(name) + "/" + std::to_string(n)).c_str(), fn, n)
          ->UseManualTime()
          ->Unit(benchmark::kMicrosecond);
  benchmark::RegisterBenchmark("reference_triad/10000000", bm_triad, 10000000)
      ->UseManualTime()
      ->Unit(benchmark::kMicrosecond);
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
  benchmark::RegisterBenchmark("reference_divsd/1core", bm_scalar_unit<false>)->UseManualTime()->Unit(benchmark::kMicrosecond);
  benchmark::RegisterBenchmark("reference_sqrtsd/1core", bm_scalar_unit<true>)->UseManualTime()->Unit(benchmark::kMicrosecond);
#endif
}

}  // namespace sphbench

int main(int argc, char** argv) {
  Kokkos::ScopeGuard guard(argc, argv);
  sphbench::register_all();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  const sphbench::Machine m = sphbench::detect_machine();
  benchmark::AddCustomContext("sphshear_execution_space", sphbench::Exec::name());
  benchmark::AddCustomContext("sphshear_concurrency", std::to_string(sphbench::Exec().concurrency()));
  benchmark::AddCustomContext("sphshear_kokkos_version", sph::kokkos_version_string());
  benchmark::AddCustomContext("sphshear_cpu_model", m.cpu_model);
  benchmark::AddCustomContext("sphshear_load_average_at_start", sphbench::load_average());
  benchmark::AddCustomContext("sphshear_state",
                              "sc lattice h = s, perturbed +-0.2 s (no packing), streaming velocity, "
                              "Lees-Edwards offset 0.37 L, default physics of inputs/default.toml");
  benchmark::RunSpecifiedBenchmarks();
  sphbench::state_cache().clear();  // the Views must go before Kokkos is finalised
  benchmark::Shutdown();
  return 0;
}
