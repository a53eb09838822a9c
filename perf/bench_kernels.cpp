// Per-kernel benchmarks (Google Benchmark) of the operators of one step, plus the stress reduction of a
// sample, on the sheared benchmark state of bench_common.hpp at N = 1e3, 1.25e5 and 1e6 particles. Each
// kernel runs as step() launches it (src/engine/ensemble.hpp): on a batch of one member (kernels/batch.hpp), made
// once outside the timing.
//
//   cell_list        build_cell_list of range (2 + skin) h, skin = run.neighbor_skin of the default input (0.3)
//   neighbor_list    build_neighbor_list: the stored (Verlet) list within (2 + skin) h, from that cell list
//   density          filter_and_density: one pass over that stored list that filters the exact list within
//                    2h out of it (with the pair geometry the force launch reads, on host backends) and sums
//                    the density; Tait pressure, P/rho^2 and 1/rho (no predictor)
//   forces           compute_accelerations (pressure + Cleary viscous pair forces; no kick), from the exact
//                    list's kept geometry where the engine would keep it (host backends, small N: see
//                    keep_pair_geometry in src/engine/ensemble.hpp; SPHSHEAR_PAIR_GEOMETRY overrides)
//   forces_recompute the same, always computing the pair vectors from the positions (as on GPUs)
//   stress           reduce_states (the per-sample stress and energy sums; not part of step())
//   kick_drift       kick_drift: half kick, drift and Lees–Edwards remap
//   *_half           neighbor_list, density, forces, forces_recompute and stress with half lists (each pair
//                    once, the partner's share scattered: run.pair_list = "half", the default on the host)
//
// Each iteration is timed by hand around the kernel and a fence of the execution space (manual time).
// Counters: items_per_second = particles per second, pairs_per_second = entries of the list the kernel
// walks per second (directed pairs: the full list holds each pair twice, and each kernel pass visits both;
// the stored list for neighbor_list and density, the exact list otherwise), flop_per_second =
// the operation counts of bench_common.hpp per second. reference_triad is a STREAM-like triad
// a = b + s c over 1e7 doubles (bytes_per_second counts 24 bytes per element), the memory bandwidth that
// docs/performance.md compares the kernels with; reference_divsd and reference_sqrtsd the issue rate of one
// core's scalar divide and square root (ops_per_second). others_cpu is the share of the machine that other processes
// used during the benchmark (bench_common.hpp, OtherLoad): above a few per cent the figures are low.
//
//   bench_kernels [--kokkos-threads=N] [Google Benchmark flags, e.g. --benchmark_filter=/1000/]
#include <cmath>
#include <cstdint>
#include <map>
#include <memory>
#include <string>

#include <benchmark/benchmark.h>
#include <Kokkos_Core.hpp>

#include "app/kokkos_args.hpp"
#include "bench_common.hpp"
#include "engine/openmp_wait.hpp"
#include "density.hpp"
#include "forces.hpp"
#include "integrate.hpp"
#include "engine/simulation.hpp"
#include "stress.hpp"

namespace sphbench {

// The state of one size, built once (outside any timing) and shared by all kernels of that size.
struct KernelState {
  int n_per_side = 0;
  int n = 0;
  sph::Derived derived{};
  sph::SPHParams params{};
  double shear_rate = 0.0;
  double cutoff = 0.0;        // 2h: the exact list
  double stored_range = 0.0;  // (2 + skin) h: the stored list
  sph::CellGrid grid{};      // cells for the stored range
  sph::LeesEdwardsBox box{};
  sph::Batch<Mem> batch;      // one member: the box, params, dt, list range
  sph::Batch<Mem> batch_back; // the same with -dt (kick_drift runs forward and backward)
  sph::Fields<Mem> f;
  sph::CellList<Mem> cells;
  sph::NeighborList<Mem> stored, list;  // stored (Verlet) list and the exact list filtered from it
  sph::NeighborList<Mem> stored_half, list_half;  // the same as half lists (each pair once)
  sph::PairScatter<Exec> density_scatter, force_scatter;  // the half lists' partner sums
  // kick_drift moves particles: it works on copies of x and v (and the same a).
  sph::Fields<Mem> f_int;
  std::int64_t pairs = 0;         // directed pairs in the exact list
  std::int64_t stored_pairs = 0;  // directed pairs in the stored list
  std::int64_t half_pairs = 0;    // entries (pairs) of the exact half list
  std::int64_t stored_half_pairs = 0;
  std::int64_t candidates = 0;    // candidates the stencil hands to the distance test
  std::int64_t candidates_half = 0;  // the same for a half list (the stencil's forward half)
  Kokkos::View<sph::StateSums*, Mem> sums;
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
    const sph::Config config = bench_config(s->n_per_side);
    sph::Simulation<Exec> sim = sheared_simulation(config);
    s->n = sim.n_particles();
    s->derived = sim.derived();
    s->params = sim.params();
    s->shear_rate = sim.config().shear.shear_rate;
    s->cutoff = s->params.cutoff();
    s->stored_range = (2.0 + sph::effective_neighbor_skin(config)) * s->derived.h;
    s->box = sph::LeesEdwardsBox{s->derived.L, sim.offset(), s->shear_rate * s->derived.L};
    s->f = sph::make_fields<Mem>(s->n);
    Kokkos::deep_copy(s->f.x, to_vector_view("sphbench::x", sim.positions()));
    Kokkos::deep_copy(s->f.v, to_vector_view("sphbench::v", sim.velocities()));
    Kokkos::deep_copy(s->f.a, to_vector_view("sphbench::a", sim.accelerations()));
  }
  sph::MemberData md = sph::member_geometry(s->box, s->stored_range);
  md.params = s->params;
  md.shear_rate = s->shear_rate;
  md.dt = s->derived.dt;
  s->batch = sph::single_member_batch<Mem>(md, s->n);
  md.dt = -md.dt;
  s->batch_back = sph::single_member_batch<Mem>(md, s->n);
  s->grid = sph::cell_grid(s->derived.L, s->stored_range);
  s->sums = Kokkos::View<sph::StateSums*, Mem>("sphbench::sums", 1);

  using Box = sph::LeesEdwardsBox;
  Exec exec;
  sph::build_cell_list(exec, s->batch, 1, s->grid, s->f.x, s->cells);
  sph::build_neighbor_list<Box>(exec, s->batch, s->f.x, s->cells, s->stored, s->f.x_ref);
  // rho, P, P/rho^2, 1/rho and the exact list; then the exact lists keep the pair geometry as the engine
  // would decide (src/engine/ensemble.hpp, keep_pair_geometry; SPHSHEAR_PAIR_GEOMETRY applies).
  sph::filter_and_density<Box>(exec, s->batch, s->f, s->stored, s->list, false, sph::PairScatter<Exec>());
  exec.fence();
  const sph::PairGeometry mode = sph::engine_options_from_environment().pair_geometry;
  s->list.keep_geometry =
      sph::keep_pair_geometry(mode, s->n, s->list.capacity, exec.concurrency(), kHostExec);
  s->stored_half.half = true;
  s->density_scatter = sph::PairScatter<Exec>(exec, s->n, "sphbench::density_scatter");
  s->force_scatter = sph::PairScatter<Exec>(exec, 3 * s->n, "sphbench::force_scatter");
  sph::build_neighbor_list<Box>(exec, s->batch, s->f.x, s->cells, s->stored_half, s->f.x_ref);
  // The half list's densities equal the full list's to round-off; the full list's are kept.
  sph::Fields<Mem> scratch = sph::make_fields<Mem>(s->n);
  Kokkos::deep_copy(scratch.x, s->f.x);
  sph::filter_and_density<Box>(exec, s->batch, scratch, s->stored_half, s->list_half, false, s->density_scatter);
  exec.fence();
  s->list_half.keep_geometry =
      sph::keep_pair_geometry(mode, s->n, s->list_half.capacity, exec.concurrency(), kHostExec);
  // Once more, so that the kept geometry (if any) is there for the force benchmarks.
  sph::filter_and_density<Box>(exec, s->batch, s->f, s->stored, s->list, false, sph::PairScatter<Exec>());
  sph::filter_and_density<Box>(exec, s->batch, scratch, s->stored_half, s->list_half, false, s->density_scatter);
  exec.fence();
  s->pairs = count_pairs(s->list);
  s->stored_pairs = count_pairs(s->stored);
  s->half_pairs = count_pairs(s->list_half);
  s->stored_half_pairs = count_pairs(s->stored_half);
  s->candidates = count_candidates(s->cells, s->box, s->n);
  s->candidates_half = count_candidates(s->cells, s->box, s->n, true);
  s->f_int = s->f;
  s->f_int.x = sph::VectorView<Mem>("sphbench::x_int", s->n);
  s->f_int.v = sph::VectorView<Mem>("sphbench::v_int", s->n);
  Kokkos::deep_copy(s->f_int.x, s->f.x);
  Kokkos::deep_copy(s->f_int.v, s->f.v);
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

using Box = sph::LeesEdwardsBox;

void bm_cell_list(benchmark::State& st, int n) {
  KernelState& s = state_for(n);
  const Exec exec;
  timed_loop(st, [&] { sph::build_cell_list(exec, s.batch, 1, s.grid, s.f.x, s.cells); });
  set_counters(st, s, 0, 0.0);
  st.counters["range_over_h"] = s.stored_range / s.derived.h;
}

void bm_neighbor_list(benchmark::State& st, int n) {
  KernelState& s = state_for(n);
  const Exec exec;
  timed_loop(st, [&] { sph::build_neighbor_list<Box>(exec, s.batch, s.f.x, s.cells, s.stored, s.f.x_ref); });
  set_counters(st, s, s.stored_pairs, 0.0);
  st.counters["range_over_h"] = s.stored_range / s.derived.h;
  st.counters["candidates_per_second"] =
      benchmark::Counter(static_cast<double>(st.iterations()) * static_cast<double>(s.candidates), benchmark::Counter::kIsRate);
}

// pairs_per_second: the stored entries walked; flop_per_second: the useful work of the exact pairs.
void bm_density(benchmark::State& st, int n) {
  KernelState& s = state_for(n);
  const Exec exec;
  timed_loop(st, [&] { sph::filter_and_density<Box>(exec, s.batch, s.f, s.stored, s.list, false, s.density_scatter); });
  set_counters(st, s, s.stored_pairs, static_cast<double>(s.pairs) * kFlopDensityPair + s.n * kFlopDensityParticle);
  st.counters["exact_pairs_per_particle"] = static_cast<double>(s.pairs) / s.n;
}

// The force launch on the full (Half = false) or half list, reading the kept pair geometry where the engine
// would keep it, or always recomputing the pair vectors (Recompute).
template <bool Half, bool Recompute>
void bm_forces(benchmark::State& st, int n) {
  KernelState& s = state_for(n);
  const Exec exec;
  sph::NeighborList<Mem> list = Half ? s.list_half : s.list;
  if (Recompute) list.keep_geometry = false;
  timed_loop(st, [&] { sph::compute_accelerations<Box>(exec, s.batch, s.f, s.f.v, list, false, s.force_scatter); });
  const std::int64_t pairs = Half ? s.half_pairs : s.pairs;
  set_counters(st, s, pairs, static_cast<double>(pairs) * (Half ? kFlopForceHalfPair : kFlopForcePair) +
                                 s.n * kFlopForceParticle);
}

void bm_stress(benchmark::State& st, int n) {
  KernelState& s = state_for(n);
  const Exec exec;
  timed_loop(st, [&] { sph::reduce_states<Box>(exec, s.batch, s.f, s.list, s.sums); });
  set_counters(st, s, s.pairs, static_cast<double>(s.pairs) * kFlopStressPair + s.n * kFlopStressParticle);
}

// The half-list versions (run.pair_list = "half"): each pair once, the partner's share scattered
// (kernels/pair_scatter.hpp). pairs_per_second counts the pairs computed (entries of the half list).
void bm_neighbor_list_half(benchmark::State& st, int n) {
  KernelState& s = state_for(n);
  const Exec exec;
  timed_loop(st, [&] { sph::build_neighbor_list<Box>(exec, s.batch, s.f.x, s.cells, s.stored_half, s.f.x_ref); });
  set_counters(st, s, s.stored_half_pairs, 0.0);
  st.counters["candidates_per_second"] = benchmark::Counter(
      static_cast<double>(st.iterations()) * static_cast<double>(s.candidates_half), benchmark::Counter::kIsRate);
}

void bm_density_half(benchmark::State& st, int n) {
  KernelState& s = state_for(n);
  const Exec exec;
  timed_loop(st, [&] { sph::filter_and_density<Box>(exec, s.batch, s.f, s.stored_half, s.list_half, false, s.density_scatter); });
  set_counters(st, s, s.stored_half_pairs,
               static_cast<double>(s.half_pairs) * kFlopDensityHalfPair + s.n * kFlopDensityParticle);
}

void bm_stress_half(benchmark::State& st, int n) {
  KernelState& s = state_for(n);
  const Exec exec;
  timed_loop(st, [&] { sph::reduce_states<Box>(exec, s.batch, s.f, s.list_half, s.sums); });
  set_counters(st, s, s.half_pairs, static_cast<double>(s.half_pairs) * kFlopStressPair + s.n * kFlopStressParticle);
}

// kick_drift forward and then backward (-dt) per iteration, so the particles stay where they are; the time
// and the counters are those of one call.
void bm_kick_drift(benchmark::State& st, int n) {
  KernelState& s = state_for(n);
  const Exec exec;
  const OtherLoad others;
  for (auto _ : st) {
    const auto t0 = Clock::now();
    sph::kick_drift(exec, s.batch, s.f_int);
    exec.fence();
    st.SetIterationTime(seconds_since(t0));
    sph::kick_drift(exec, s.batch_back, s.f_int);
    exec.fence();
  }
  st.counters["others_cpu"] = others.fraction();
  set_counters(st, s, 0, s.n * kFlopKickDriftParticle);
}

// Memory bandwidth reference: a[i] = b[i] + 3 c[i] over n doubles (24 bytes per element).
void bm_triad(benchmark::State& st, int n) {
  Kokkos::View<double*, Mem> a("sphbench::a", n), b("sphbench::b", n), c("sphbench::c", n);
  Kokkos::deep_copy(b, 1.0);
  Kokkos::deep_copy(c, 2.0);
  timed_loop(st, [&] {
    Kokkos::parallel_for(
        "sphbench::triad", Kokkos::RangePolicy<Exec>(0, n), KOKKOS_LAMBDA(const int i) { a(i) = b(i) + 3.0 * c(i); });
  });
  st.counters["bytes_per_second"] =
      benchmark::Counter(static_cast<double>(st.iterations()) * 24.0 * n, benchmark::Counter::kIsRate);
}

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
// Issue rate of one core's scalar double divide (or square root): 8 independent chains, so the unit's
// throughput, not its latency, is measured.
template <bool Sqrt>
void bm_scalar_unit(benchmark::State& st) {
  const long iterations = 1 << 20;
  for (auto _ : st) {
    double x[8] = {1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 1.7, 1.8};
    const double y = 1.0000001;
    const auto t0 = Clock::now();
    for (long k = 0; k < iterations; ++k)
      for (double& v : x) {
        if constexpr (Sqrt)
          __asm__ volatile("sqrtsd %1, %0" : "=x"(v) : "x"(v));
        else
          __asm__ volatile("divsd %1, %0" : "+x"(v) : "x"(y));
      }
    st.SetIterationTime(seconds_since(t0));
    benchmark::DoNotOptimize(x);
  }
  st.counters["ops_per_second"] =
      benchmark::Counter(static_cast<double>(st.iterations()) * 8.0 * iterations, benchmark::Counter::kIsRate);
}
#endif

void register_all() {
  using Fn = void (*)(benchmark::State&, int);
  const std::pair<const char*, Fn> kernels[] = {
      {"cell_list", bm_cell_list},
      {"neighbor_list", bm_neighbor_list},
      {"density", bm_density},
      {"forces", bm_forces<false, false>},
      {"forces_recompute", bm_forces<false, true>},
      {"stress", bm_stress},
      {"kick_drift", bm_kick_drift},
      {"neighbor_list_half", bm_neighbor_list_half},
      {"density_half", bm_density_half},
      {"forces_half", bm_forces<true, false>},
      {"forces_half_recompute", bm_forces<true, true>},
      {"stress_half", bm_stress_half}};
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
  sph::restart_with_short_spin_waits(argv);  // as the sphshear program runs (openmp_wait.hpp)
  sph::KokkosArguments args(argc, argv);  // --kokkos-threads=N or --kokkos-num-threads=N, on any Kokkos
  Kokkos::ScopeGuard guard(args.argc(), args.argv());
  sphbench::register_all();
  benchmark::Initialize(&args.argc(), args.argv());
  if (benchmark::ReportUnrecognizedArguments(args.argc(), args.argv())) return 1;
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
