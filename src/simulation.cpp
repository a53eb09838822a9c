#include "simulation.hpp"

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>
#include <string>

#include <fmt/format.h>

#include "density.hpp"
#include "forces.hpp"
#include "integrate.hpp"
#include "packing.hpp"
#include "pair_geometry.hpp"
#include "profiling.hpp"

namespace sph {

namespace {

// Host vector (n x 3 row-major) <-> View, whatever the View's layout.
template <class View>
void copy_in(const View& view, const std::vector<double>& data) {
  auto host = Kokkos::create_mirror_view(view);
  const int n = static_cast<int>(view.extent(0));
  for (int i = 0; i < n; ++i)
    for (int a = 0; a < 3; ++a) host(i, a) = data[3 * i + a];
  Kokkos::deep_copy(view, host);
}
template <class View>
std::vector<double> copy_out3(const View& view) {
  auto host = Kokkos::create_mirror_view_and_copy(Kokkos::HostSpace(), view);
  const int n = static_cast<int>(view.extent(0));
  std::vector<double> out(3 * static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i)
    for (int a = 0; a < 3; ++a) out[3 * i + a] = host(i, a);
  return out;
}
template <class View>
std::vector<double> copy_out1(const View& view) {
  auto host = Kokkos::create_mirror_view_and_copy(Kokkos::HostSpace(), view);
  return std::vector<double>(host.data(), host.data() + host.extent(0));
}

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

}  // namespace

template <class E>
Simulation<E>::Simulation(const Config& config, Boundary boundary, const E& exec)
    : config_(config), derived_(derive(config)), boundary_(boundary), exec_(exec) {
  n_ = static_cast<int>(derived_.n_particles);
  dt_ = derived_.dt;
  params_.mass = derived_.mass;
  params_.h = derived_.h;
  params_.eta0 = config.fluid.eta0;
  params_.xi = config.fluid.xi;
  params_.epsilon = config.fluid.epsilon;
  params_.eos = TaitEOS{config.fluid.rho0, config.fluid.B, config.fluid.eos_exponent};
  x_ = VectorView<memory_space>("sph::x", n_);
  v_ = VectorView<memory_space>("sph::v", n_);
  v_pred_ = VectorView<memory_space>("sph::v_pred", n_);
  a_ = VectorView<memory_space>("sph::a", n_);
  rho_ = ScalarView<memory_space>("sph::rho", n_);
  p_ = ScalarView<memory_space>("sph::pressure", n_);
  set_lattice();
}

template <class E>
template <class F>
void Simulation<E>::with_box(F&& f) const {
  if (boundary_ == Boundary::Periodic) {
    f(PeriodicBox{derived_.L});
  } else {
    f(LeesEdwardsBox{derived_.L, offset(), config_.shear.shear_rate * derived_.L});
  }
}

template <class E>
double Simulation<E>::offset() const {
  if (boundary_ == Boundary::Periodic) return 0.0;
  const double gamma = strain();
  return derived_.L * (gamma - std::floor(gamma));
}

template <class E>
void Simulation<E>::set_lattice() {
  const int n = static_cast<int>(config_.particles.n_per_side);
  const double s = derived_.s, half = 0.5 * derived_.L;
  std::vector<double> x(3 * static_cast<std::size_t>(n_)), v(x.size(), 0.0);
  int i = 0;
  for (int ix = 0; ix < n; ++ix)
    for (int iy = 0; iy < n; ++iy)
      for (int iz = 0; iz < n; ++iz, ++i) {
        x[3 * i + 0] = (ix + 0.5) * s - half;
        x[3 * i + 1] = (iy + 0.5) * s - half;
        x[3 * i + 2] = (iz + 0.5) * s - half;
      }
  copy_in(x_, x);
  copy_in(v_, v);
  step_ = 0;
}

template <class E>
void Simulation<E>::perturb(double amplitude, std::uint64_t seed) {
  std::vector<double> x = positions();
  std::mt19937_64 gen(seed);
  const double L = derived_.L;
  for (double& xa : x) {
    xa += amplitude * derived_.s * (2.0 * uniform01(gen) - 1.0);
    xa -= L * std::floor((xa + 0.5 * L) / L);
  }
  copy_in(x_, x);
}

template <class E>
void Simulation<E>::set_state(const std::vector<double>& x, const std::vector<double>& v) {
  if (x.size() != 3 * static_cast<std::size_t>(n_) || v.size() != x.size())
    throw std::invalid_argument(fmt::format("set_state: expected {} values, got {} and {}", 3 * n_, x.size(), v.size()));
  std::vector<double> xw = x;
  const double L = derived_.L;
  for (double& xa : xw) xa -= L * std::floor((xa + 0.5 * L) / L);
  copy_in(x_, xw);
  copy_in(v_, v);
}

template <class E>
void Simulation<E>::set_streaming_velocity() {
  const double rate = config_.shear.shear_rate;
  auto x = x_;
  auto v = v_;
  Kokkos::parallel_for(
      "sph::streaming_velocity", Kokkos::RangePolicy<E>(exec_, 0, n_), KOKKOS_LAMBDA(const int i) {
        v(i, 0) = 0.0;
        v(i, 1) = 0.0;
        v(i, 2) = rate * x(i, 0);
      });
  exec_.fence();
}

template <class E>
PackingOutcome Simulation<E>::pack() {
  ProfilingRegion region("sph::pack");
  const double s = derived_.s;
  const double Ls = static_cast<double>(config_.particles.n_per_side);  // box edge in units of s
  const double hs = config_.particles.h_over_s;
  const PeriodicBox box{Ls};
  // Work in units of s.
  VectorView<memory_space> xs("sph::pack_x", n_), u("sph::pack_u", n_), grad("sph::pack_grad", n_);
  ScalarView<memory_space> gamma("sph::pack_gamma", n_);
  {
    auto x = x_;
    const double inv_s = 1.0 / s;
    Kokkos::parallel_for(
        "sph::pack_scale_in", Kokkos::RangePolicy<E>(exec_, 0, n_), KOKKOS_LAMBDA(const int i) {
          for (int a = 0; a < 3; ++a) xs(i, a) = x(i, a) * inv_s;
        });
  }
  CellList<memory_space> cells;
  NeighborList<memory_space> list;
  const PackingParams pp{hs, kPackingBeta, kPackingZeta / hs, kPackingDt * hs};
  const double tol = config_.packing.tolerance;
  PackingOutcome out;
  std::int64_t k = 0;
  PackingSums norms;
  for (;; ++k) {
    build_cell_list(exec_, Ls, 2.0 * hs, xs, cells);
    build_neighbor_list(exec_, box, 2.0 * hs, xs, cells, list);
    compute_packing_field(exec_, box, hs, xs, list, grad, gamma);
    norms = reduce_packing(exec_, grad, u, gamma);
    if (!std::isfinite(norms.max_grad) || !std::isfinite(norms.max_speed))
      throw std::runtime_error(fmt::format("packing diverged at step {} (non-finite gradient or speed)", k));
    if (norms.max_grad < tol && norms.max_speed < tol) break;
    if (k >= config_.packing.max_steps)
      throw std::runtime_error(fmt::format(
          "packing did not converge in packing.max_steps = {} steps: max|grad Gamma| s = {:.3e}, max|u| = {:.3e} "
          "(packing.tolerance = {:.3e}); raise packing.max_steps or packing.tolerance",
          config_.packing.max_steps, norms.max_grad, norms.max_speed, tol));
    packing_step(exec_, pp, Ls, xs, u, grad);
  }
  out.steps = k;
  out.converged = true;
  out.max_grad_gamma = norms.max_grad;
  out.max_speed = norms.max_speed;
  out.mean_gamma = norms.gamma_sum / n_;
  {
    auto x = x_;
    auto v = v_;
    Kokkos::parallel_for(
        "sph::pack_scale_out", Kokkos::RangePolicy<E>(exec_, 0, n_), KOKKOS_LAMBDA(const int i) {
          for (int a = 0; a < 3; ++a) {
            x(i, a) = xs(i, a) * s;
            v(i, a) = 0.0;
          }
        });
  }
  step_ = 0;
  rebuild_neighbors();
  compute_density();
  const StateSums rest = sums();
  const double inv_v = 1.0 / derived_.volume;
  out.resting_pressure = (rest.potential(0, 0) + rest.potential(1, 1) + rest.potential(2, 2)) * inv_v / 3.0;
  out.resting_density_mean = rest.density / n_;
  return out;
}

template <class E>
void Simulation<E>::rebuild_neighbors() {
  const double cutoff = params_.cutoff();
  build_cell_list(exec_, derived_.L, cutoff, x_, cells_);
  with_box([&](const auto& box) { build_neighbor_list(exec_, box, cutoff, x_, cells_, neighbors_); });
}

template <class E>
void Simulation<E>::compute_density() {
  with_box([&](const auto& box) { sph::compute_density(exec_, box, params_, x_, neighbors_, rho_, p_); });
}

template <class E>
void Simulation<E>::compute_accelerations(const VectorView<memory_space>& velocity) {
  with_box([&](const auto& box) {
    sph::compute_accelerations(exec_, box, params_, x_, velocity, rho_, p_, neighbors_, a_);
  });
}

template <class E>
void Simulation<E>::prepare() {
  rebuild_neighbors();
  compute_density();
  compute_accelerations(v_);
  exec_.fence();
}

template <class E>
void Simulation<E>::step() {
  const double half = 0.5 * dt_;
  kick(exec_, v_, v_, a_, half);  // v_half
  ++step_;
  const double L = derived_.L;
  const LeesEdwardsRemap remap{L, offset(), boundary_ == Boundary::Periodic ? 0.0 : config_.shear.shear_rate * L};
  drift_and_remap(exec_, x_, v_, dt_, remap);
  rebuild_neighbors();
  compute_density();
  kick(exec_, v_pred_, v_, a_, half);  // predicted v~ = v_half + a dt/2
  compute_accelerations(v_pred_);
  kick(exec_, v_, v_, a_, half);  // v = v_half + a_new dt/2
  exec_.fence();
}

template <class E>
StateSums Simulation<E>::sums() {
  StateSums s;
  with_box([&](const auto& box) {
    s = reduce_state(exec_, box, params_, boundary_ == Boundary::Periodic ? 0.0 : config_.shear.shear_rate, x_, v_,
                     rho_, p_, neighbors_);
  });
  return s;
}

template <class E>
Tensor Simulation<E>::to_tensor(const Tensor3& t, double inv_volume) {
  Tensor out;
  for (int k = 0; k < 9; ++k) out[k] = t.t[k] * inv_volume;
  return out;
}

template <class E>
Sample Simulation<E>::sample() {
  const StateSums s = sums();
  const double inv_v = 1.0 / derived_.volume;
  Sample out;
  out.step = step_;
  out.time = time();
  out.strain = strain();
  out.stress_kinetic = to_tensor(s.kinetic, inv_v);
  out.stress_potential = to_tensor(s.potential, inv_v);
  out.stress_dissipative = to_tensor(s.dissipative, inv_v);
  out.density_mean = s.density / n_;
  out.pressure_eos_mean = s.pressure / n_;
  out.kinetic_energy_peculiar = s.kinetic_energy_peculiar;
  return out;
}

template <class E>
Snapshot Simulation<E>::snapshot() {
  // Accelerations of the stored state: forces from (x, v) itself, not from the integrator's predictor.
  VectorView<memory_space> a_keep("sph::a_keep", n_);
  Kokkos::deep_copy(exec_, a_keep, a_);
  compute_accelerations(v_);
  Snapshot out;
  out.step = step_;
  out.time = time();
  out.strain = strain();
  out.lees_edwards_offset = offset();
  out.n_particles = n_;
  out.position = positions();
  out.velocity = velocities();
  out.acceleration = accelerations();
  out.density = densities();
  out.pressure = pressures();
  Kokkos::deep_copy(exec_, a_, a_keep);
  exec_.fence();
  const Sample s = sample();
  out.stress_kinetic = s.stress_kinetic;
  out.stress_potential = s.stress_potential;
  out.stress_dissipative = s.stress_dissipative;
  return out;
}

template <class E>
std::vector<double> Simulation<E>::positions() const { exec_.fence(); return copy_out3(x_); }
template <class E>
std::vector<double> Simulation<E>::velocities() const { exec_.fence(); return copy_out3(v_); }
template <class E>
std::vector<double> Simulation<E>::accelerations() const { exec_.fence(); return copy_out3(a_); }
template <class E>
std::vector<double> Simulation<E>::densities() const { exec_.fence(); return copy_out1(rho_); }
template <class E>
std::vector<double> Simulation<E>::pressures() const { exec_.fence(); return copy_out1(p_); }

template <class E>
std::vector<std::vector<int>> Simulation<E>::neighbor_sets() {
  rebuild_neighbors();
  exec_.fence();
  auto counts = Kokkos::create_mirror_view_and_copy(Kokkos::HostSpace(), neighbors_.counts);
  auto nb = Kokkos::create_mirror_view_and_copy(Kokkos::HostSpace(), neighbors_.neighbors);
  std::vector<std::vector<int>> out(n_);
  for (int i = 0; i < n_; ++i) {
    for (int k = 0; k < counts(i); ++k) out[i].push_back(nb(i, k));
    std::sort(out[i].begin(), out[i].end());
  }
  return out;
}

#ifdef KOKKOS_ENABLE_SERIAL
template class Simulation<Kokkos::Serial>;
#endif
#ifdef KOKKOS_ENABLE_OPENMP
template class Simulation<Kokkos::OpenMP>;
#endif
#ifdef KOKKOS_ENABLE_CUDA
template class Simulation<Kokkos::Cuda>;
#endif
#ifdef KOKKOS_ENABLE_HIP
#if KOKKOS_VERSION >= 40000
template class Simulation<Kokkos::HIP>;
#else
template class Simulation<Kokkos::Experimental::HIP>;
#endif
#endif

}  // namespace sph
