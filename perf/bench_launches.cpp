// The step in one launch (kernels/step_launch.hpp) against a launch per phase, interleaved in one process:
// on a host whose speed drifts by tens of per cent within minutes, two separate runs seconds apart compare
// the host as much as the code. Here one simulation of the benchmark state (bench_common.hpp) advances in
// slices of --steps steps, alternately in the two forms (Ensemble::set_one_launch; both give the same
// bits, so the state goes on as one trajectory), the form that goes first swapping every round. Each round
// gives the ratio of the two slices' times; the table has the medians and quartiles of those ratios, the
// median time per step of each form, and the launches' count on the one-launch side.
//
//   bench_launches [--kokkos-threads=N] [--n-per-side N] [--rounds R] [--steps S] [--members K]
//
// --members K > 1 runs an ensemble of K perturbed copies (Ensemble::step()) instead of a single run.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <vector>

#include <Kokkos_Core.hpp>

#include "app/kokkos_args.hpp"
#include "bench_common.hpp"
#include "engine/openmp_wait.hpp"
#include "engine/ensemble.hpp"

namespace {

struct Options {
  int n_per_side = 10, rounds = 40, steps = 200, members = 1;
};

int parse_int(const std::string& flag, const char* value, int lo, int hi) {
  char* end = nullptr;
  const long v = std::strtol(value, &end, 10);
  if (end == value || *end != '\0' || v < lo || v > hi)
    throw std::invalid_argument(flag + " must be a whole number in " + std::to_string(lo) + ".." + std::to_string(hi) +
                                " (got '" + value + "')");
  return static_cast<int>(v);
}

Options parse(int argc, char** argv) {
  Options o;
  for (int k = 1; k < argc; ++k) {
    const std::string a = argv[k];
    if (a == "--help") {
      std::puts("usage: bench_launches [--kokkos-threads=N] [--n-per-side N] [--rounds R] [--steps S] [--members K]");
      std::exit(0);
    }
    if (k + 1 >= argc) throw std::invalid_argument("unknown argument or missing value: " + a);
    const char* v = argv[++k];
    if (a == "--n-per-side")
      o.n_per_side = parse_int(a, v, 5, 200);
    else if (a == "--rounds")
      o.rounds = parse_int(a, v, 2, 100000);
    else if (a == "--steps")
      o.steps = parse_int(a, v, 1, 1000000);
    else if (a == "--members")
      o.members = parse_int(a, v, 1, 1024);
    else
      throw std::invalid_argument("unknown argument: " + a);
  }
  return o;
}

double quantile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  const double pos = q * static_cast<double>(v.size() - 1);
  const std::size_t i = static_cast<std::size_t>(pos);
  const double f = pos - static_cast<double>(i);
  return i + 1 < v.size() ? v[i] * (1.0 - f) + v[i + 1] * f : v[i];
}

}  // namespace

int main(int argc, char** argv) {
  sph::restart_with_short_spin_waits(argv);  // as the sphshear program runs (openmp_wait.hpp)
  sph::KokkosArguments args(argc, argv);  // --kokkos-threads=N or --kokkos-num-threads=N, on any Kokkos
  Kokkos::initialize(args.argc(), args.argv());
  int status = 0;
  try {
    const Options o = parse(args.argc(), args.argv());
    const sph::Config c = sphbench::bench_config(o.n_per_side);
    sph::Ensemble<sphbench::Exec> ens(std::vector<sph::Config>(o.members, c), sph::Boundary::LeesEdwards,
                                      sphbench::Exec(), sph::engine_options_from_environment());
    for (int k = 0; k < o.members; ++k) {
      sph::Simulation<sphbench::Exec> one = sphbench::sheared_simulation(c, sphbench::kSeed + k);
      ens.set_state(k, one.positions(), one.velocities());
      ens.set_step(k, one.step_count());
    }
    ens.prepare();
    for (int s = 0; s < o.steps; ++s) ens.step();  // the first rebuilds and allocations
    std::vector<double> ratio, t_one, t_split;
    std::int64_t one_steps = 0, one_launched = 0;
    for (int r = 0; r < o.rounds; ++r) {
      double t[2] = {0.0, 0.0};
      for (int turn = 0; turn < 2; ++turn) {
        const int form = (turn + r) % 2;  // 0: one launch, 1: a launch per phase
        ens.set_one_launch(form == 0);
        const std::int64_t before = ens.one_launch_steps();
        const auto t0 = sphbench::Clock::now();
        for (int s = 0; s < o.steps; ++s) ens.step();
        ens.exec().fence();
        t[form] = sphbench::seconds_since(t0) / o.steps;
        if (form == 0) {
          one_steps += o.steps;
          one_launched += ens.one_launch_steps() - before;
        }
      }
      ratio.push_back(t[1] / t[0]);
      t_one.push_back(t[0]);
      t_split.push_back(t[1]);
    }
    const int n = ens.particles_per_member();
    std::printf("N = %d, %d member(s), %d thread(s) of %s, %d rounds of %d steps per form\n", n, o.members,
                sphbench::Exec().concurrency(), sphbench::Exec::name(), o.rounds, o.steps);
    std::printf("one launch:         median %.1f us per step (quartiles %.1f-%.1f); %.1f %% of its steps whole in one launch\n",
                1e6 * quantile(t_one, 0.5), 1e6 * quantile(t_one, 0.25), 1e6 * quantile(t_one, 0.75),
                100.0 * static_cast<double>(one_launched) / static_cast<double>(one_steps));
    std::printf("launch per phase:   median %.1f us per step (quartiles %.1f-%.1f)\n", 1e6 * quantile(t_split, 0.5),
                1e6 * quantile(t_split, 0.25), 1e6 * quantile(t_split, 0.75));
    std::printf("speed-up of one launch, per round: median %.3f (quartiles %.3f-%.3f, range %.3f-%.3f)\n",
                quantile(ratio, 0.5), quantile(ratio, 0.25), quantile(ratio, 0.75), quantile(ratio, 0.0),
                quantile(ratio, 1.0));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_launches: %s\n", e.what());
    status = 2;
  }
  Kokkos::finalize();
  return status;
}
