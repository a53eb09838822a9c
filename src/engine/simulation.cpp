#include "engine/simulation.hpp"

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>
#include <string>

#include <fmt/format.h>

#include "packing.hpp"
#include "pair_geometry.hpp"
#include "engine/profiling.hpp"

namespace sph {

namespace {

// Uniform double in [0, 1) from the top 53 bits of a 64-bit Mersenne twister (exactly specified by the
// C++ standard, so the same seed gives the same numbers on every platform).
double uniform01(std::mt19937_64& gen) { return static_cast<double>(gen() >> 11) * 0x1.0p-53; }

// Packing constants, in units of s and of the packing pseudo time (docs/physics.md).
// The pseudo time step and damping scale with h/s (the stiffest mode's frequency goes as s/h); at h = s,
// dt = 0.9 is safely below the stability limit (about 1.1) and zeta = 0.25 damps the slow modes of a packing
// from perturbation 0.2 in about 1200 steps (measured; zeta = 1 needed 20000).
constexpr double kPackingBeta = 1.0;
constexpr double kPackingZeta = 0.25;  // times s/h
constexpr double kPackingDt = 0.9;     // times h/s
// Collapse of a packing (docs/physics.md, "Packing"), in units of s. A packed uniform state at h = s keeps
// every pair 0.8-0.9 s apart; above h/s of about 1.1 the cubic spline's pairing instability pulls particles
// into pairs (measured from a random start: 0.88 s at h/s = 1.1, 0.68 s and falling at 1.15, 0.11 s at 1.2,
// coincident at 1.3; from a lattice perturbed by 0.2: 0.84 s at 1.1, 0.16 s at 1.2, coincident at 1.5).
constexpr double kPackingMinDistance = 0.5;     // closest pair a packed state may have
constexpr double kPackingCoincident = 0.05;     // closer than this after kPackingCollapseCheckStep: collapsed
constexpr std::int64_t kPackingCollapseCheckStep = 500;
constexpr double kPackingGammaTolerance = 0.05; // |<Gamma> / Gamma_lattice - 1| of a packed state
constexpr double kPackingLargestHoverS = 1.1;   // largest h/s measured to pack without pairs from every start

}  // namespace

template <class E>
Simulation<E>::Simulation(const Config& config, Boundary boundary, const E& exec, const EngineOptions& options)
    : ens_(std::vector<Config>{config}, boundary, exec, options) {}

template <class E>
void Simulation<E>::set_lattice() {
  const std::vector<double> x = lattice_positions(config());
  ens_.set_state(0, x, std::vector<double>(x.size(), 0.0));
  ens_.set_step(0, 0);
}

template <class E>
void Simulation<E>::set_random_positions(std::uint64_t seed) {
  std::vector<double> x(3 * static_cast<std::size_t>(n_particles()));
  std::mt19937_64 gen(seed);
  const double L = derived().L;
  for (double& xa : x) xa = L * (uniform01(gen) - 0.5);
  ens_.set_state(0, x, std::vector<double>(x.size(), 0.0));  // wraps into the box
  ens_.set_step(0, 0);
}

template <class E>
void Simulation<E>::perturb(double amplitude, std::uint64_t seed) {
  std::vector<double> x = positions();
  std::mt19937_64 gen(seed);
  for (double& xa : x) xa += amplitude * derived().s * (2.0 * uniform01(gen) - 1.0);
  ens_.set_state(0, x, velocities());  // wraps into the box
}

template <class E>
void Simulation<E>::set_streaming_velocity() {
  const double rate = config().shear.shear_rate;
  const auto x = ens_.fields().x, v = ens_.fields().v;
  const E& exec = ens_.exec();
  Kokkos::parallel_for(
      "sph::streaming_velocity", Kokkos::RangePolicy<E>(exec, 0, n_particles()), KOKKOS_LAMBDA(const int i) {
        v(i, 0) = 0.0;
        v(i, 1) = 0.0;
        v(i, 2) = rate * x(i, 0);
      });
  exec.fence();
}

namespace {

// Gamma of the perfect simple cubic lattice at h/s (units of s): the value a uniform packed state is near.
double lattice_gamma(double h) {
  const int reach = static_cast<int>(2.0 * h) + 1;
  double sum = 0.0;
  for (int a = -reach; a <= reach; ++a)
    for (int b = -reach; b <= reach; ++b)
      for (int c = -reach; c <= reach; ++c)
        sum += CubicSpline::W(std::sqrt(static_cast<double>(a * a + b * b + c * c)), h);
  return sum;
}

// Why a packing is refused: the closest pair, <Gamma> against the lattice, and what to try.
std::string packing_collapse_message(std::int64_t step, double min_distance, double mean_gamma, double h_over_s,
                                     const std::string& start) {
  return fmt::format(
      "packing collapsed at step {}: the closest two particles are {:.3g} s apart (a uniform packed state keeps "
      "them {} s or more apart) and <Gamma> = {:.4f} against {:.4f} of the lattice. At particles.h_over_s = {} the "
      "cubic spline's pairing instability pulls particles into pairs during packing (from packing.start = \"{}\"); "
      "use particles.h_over_s <= {} (the paper's value is 1), or packing.start = \"lattice\" with "
      "packing.perturbation = 0, which needs no packing",
      step, min_distance, kPackingMinDistance, mean_gamma, lattice_gamma(h_over_s), h_over_s, start,
      kPackingLargestHoverS);
}

}  // namespace

template <class E>
PackingOutcome Simulation<E>::pack() {
  ProfilingRegion region("sph::pack");
  const E& exec = ens_.exec();
  const int n = n_particles();
  const double s = derived().s;
  const double Ls = static_cast<double>(config().particles.n_per_side);  // box edge in units of s
  const double hs = config().particles.h_over_s;
  const PeriodicBox box{Ls};
  // Work in units of s.
  VectorView<memory_space> xs("sph::pack_x", n), u("sph::pack_u", n), grad("sph::pack_grad", n);
  ScalarView<memory_space> gamma("sph::pack_gamma", n), nearest("sph::pack_nearest", n);
  {
    const auto x = ens_.fields().x;
    const double inv_s = 1.0 / s;
    Kokkos::parallel_for(
        "sph::pack_scale_in", Kokkos::RangePolicy<E>(exec, 0, n), KOKKOS_LAMBDA(const int i) {
          for (int a = 0; a < 3; ++a) xs(i, a) = x(i, a) * inv_s;
        });
  }
  CellList<memory_space> cells;
  NeighborList<memory_space> list;
  const PackingParams pp{hs, kPackingBeta, kPackingZeta / hs, kPackingDt * hs};
  const double tol = config().packing.tolerance;
  PackingOutcome out;
  std::int64_t k = 0;
  PackingSums norms;
  for (;; ++k) {
    if (stop_flag_ != nullptr && *stop_flag_ != 0)
      throw PackingInterrupted(fmt::format("packing interrupted at step {}", k));
    build_cell_list(exec, Ls, 2.0 * hs, xs, cells);
    build_neighbor_list(exec, box, 2.0 * hs, xs, cells, list);
    compute_packing_field(exec, box, hs, xs, list, grad, gamma, nearest);
    norms = reduce_packing(exec, grad, u, gamma, nearest);
    if (norms.non_finite > 0 || !std::isfinite(norms.max_grad) || !std::isfinite(norms.max_speed))
      throw std::runtime_error(fmt::format(
          "packing diverged at step {}: {} particles have a non-finite gradient, speed or Gamma (particles.h_over_s "
          "= {})",
          k, norms.non_finite, hs));
    const bool converged = norms.max_grad < tol && norms.max_speed < tol;
    // Coincident pairs never separate again (they feel the same field): stop as soon as they appear; a random
    // start's close pairs are resolved within the first few hundred steps.
    if ((k >= kPackingCollapseCheckStep && norms.min_distance < kPackingCoincident) ||
        (converged && norms.min_distance < kPackingMinDistance))
      throw std::runtime_error(packing_collapse_message(k, norms.min_distance, norms.gamma_sum / n, hs,
                                                        config().packing.start));
    if (converged) break;
    if (k >= config().packing.max_steps)
      throw std::runtime_error(fmt::format(
          "packing did not converge in packing.max_steps = {} steps: max|grad Gamma| s = {:.3e}, max|u| = {:.3e} "
          "(packing.tolerance = {:.3e}); raise packing.max_steps or packing.tolerance",
          config().packing.max_steps, norms.max_grad, norms.max_speed, tol));
    packing_step(exec, pp, Ls, xs, u, grad);
  }
  const double gamma_lattice = lattice_gamma(hs);
  if (std::fabs(norms.gamma_sum / n / gamma_lattice - 1.0) > kPackingGammaTolerance)
    throw std::runtime_error(packing_collapse_message(k, norms.min_distance, norms.gamma_sum / n, hs,
                                                      config().packing.start));
  out.steps = k;
  out.converged = true;
  out.max_grad_gamma = norms.max_grad;
  out.max_speed = norms.max_speed;
  out.mean_gamma = norms.gamma_sum / n;
  {
    const auto x = ens_.fields().x, v = ens_.fields().v;
    Kokkos::parallel_for(
        "sph::pack_scale_out", Kokkos::RangePolicy<E>(exec, 0, n), KOKKOS_LAMBDA(const int i) {
          for (int a = 0; a < 3; ++a) {
            x(i, a) = xs(i, a) * s;
            v(i, a) = 0.0;
          }
        });
  }
  exec.fence();
  ens_.set_step(0, 0);
  ens_.prepare();
  const StateSums rest = sums();
  const double inv_v = 1.0 / derived().volume;
  out.resting_pressure = (rest.potential(0, 0) + rest.potential(1, 1) + rest.potential(2, 2)) * inv_v / 3.0;
  out.resting_density_mean = rest.density / n;
  return out;
}

#define SPHSHEAR_SIMULATION(E) template class Simulation<E>;
SPHSHEAR_FOR_EACH_EXECUTION_SPACE(SPHSHEAR_SIMULATION)
#undef SPHSHEAR_SIMULATION

}  // namespace sph
