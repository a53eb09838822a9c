// Colagrossi et al. (2012) packing: damped fictitious motion du/dt = -beta grad Gamma_i - zeta u with
// Gamma_i = s^3 sum_j W_ij, in units of the lattice spacing s (positions x/s, smoothing length h/s, box n),
// so a packed state is the same for every s. Plain periodic boundaries, no shear.
#pragma once

#include <Kokkos_Core.hpp>

#include "cell_list.hpp"
#include "cubic_spline.hpp"
#include "math.hpp"
#include "pair_geometry.hpp"
#include "reducer.hpp"
#include "types.hpp"

namespace sph {

struct PackingParams {
  double h;      // h/s
  double beta;   // force coefficient
  double zeta;   // damping rate
  double dt;     // pseudo time step
};

struct PackingSums {
  double max_grad = 0.0;       // max_i |grad Gamma_i|
  double max_speed = 0.0;      // max_i |u_i|
  double gamma_sum = 0.0;      // sum_i Gamma_i
  double min_distance = 1e300; // min over pairs |x_i - x_j| (within the kernel support; 1e300 without pairs)
  double non_finite = 0.0;     // particles whose gradient, speed or Gamma is NaN or Inf

  KOKKOS_INLINE_FUNCTION void join(const PackingSums& o) {
    max_grad = math::max(max_grad, o.max_grad);
    max_speed = math::max(max_speed, o.max_speed);
    gamma_sum += o.gamma_sum;
    min_distance = math::min(min_distance, o.min_distance);
    non_finite += o.non_finite;
  }
};

// grad Gamma_i = sum_j grad W_ij and Gamma_i = sum_j W_ij including the self term, in units of s (positions
// x/s, h/s, box n: then Gamma_i = s^3 sum_j W_ij and grad Gamma_i is s times the physical gradient). With a
// non-empty nearest, nearest(i) = min_j |x_i - x_j| over i's list (1e300 for an empty row).
template <class ExecutionSpace, class MemorySpace, class Box>
void compute_packing_field(const ExecutionSpace& exec, const Box& box, double h,
                           const VectorView<MemorySpace>& x, const NeighborList<MemorySpace>& list,
                           const VectorView<MemorySpace>& grad, const ScalarView<MemorySpace>& gamma,
                           const ScalarView<MemorySpace>& nearest = ScalarView<MemorySpace>()) {
  const int n = static_cast<int>(x.extent(0));
  const NeighborList<MemorySpace> nl = list;
  const bool want_nearest = nearest.extent(0) > 0;
  Kokkos::parallel_for(
      "sph::packing_field", Kokkos::RangePolicy<ExecutionSpace>(exec, 0, n), KOKKOS_LAMBDA(const int i) {
        double g[3] = {0.0, 0.0, 0.0};
        double sum = CubicSpline::W(0.0, h);
        double closest = 1e300;
        for (int k = 0; k < nl.count(i); ++k) {
          const int j = nl.neighbor(i, k);
          double d[3] = {x(i, 0) - x(j, 0), x(i, 1) - x(j, 1), x(i, 2) - x(j, 2)};
          box.minimum_image(d);
          const double r = math::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
          const double f = CubicSpline::grad_factor(r, h);
          for (int a = 0; a < 3; ++a) g[a] += f * d[a];
          sum += CubicSpline::W(r, h);
          closest = math::min(closest, r);
        }
        for (int a = 0; a < 3; ++a) grad(i, a) = g[a];
        gamma(i) = sum;
        if (want_nearest) nearest(i) = closest;
      });
}

// The norms of the packing field; with a non-empty nearest (compute_packing_field), also the closest pair.
template <class ExecutionSpace, class MemorySpace>
PackingSums reduce_packing(const ExecutionSpace& exec, const VectorView<MemorySpace>& grad,
                           const VectorView<MemorySpace>& u, const ScalarView<MemorySpace>& gamma,
                           const ScalarView<MemorySpace>& nearest = ScalarView<MemorySpace>()) {
  const int n = static_cast<int>(grad.extent(0));
  const bool want_nearest = nearest.extent(0) > 0;
  PackingSums result;
  Kokkos::parallel_reduce(
      "sph::packing_norms", Kokkos::RangePolicy<ExecutionSpace>(exec, 0, n),
      KOKKOS_LAMBDA(const int i, PackingSums& s) {
        const double g = math::sqrt(grad(i, 0) * grad(i, 0) + grad(i, 1) * grad(i, 1) + grad(i, 2) * grad(i, 2));
        const double w = math::sqrt(u(i, 0) * u(i, 0) + u(i, 1) * u(i, 1) + u(i, 2) * u(i, 2));
        // max() keeps the old value for a NaN argument: NaN and Inf are counted instead.
        if (!math::isfinite(g) || !math::isfinite(w) || !math::isfinite(gamma(i))) s.non_finite += 1.0;
        s.max_grad = math::max(s.max_grad, g);
        s.max_speed = math::max(s.max_speed, w);
        s.gamma_sum += gamma(i);
        if (want_nearest) s.min_distance = math::min(s.min_distance, nearest(i));
      },
      JoinReducer<PackingSums, Kokkos::HostSpace>(result));
  exec.fence();
  return result;
}

// One semi-implicit Euler step of the damped motion: u += dt (-beta grad - zeta u); x += dt u; wrap.
template <class ExecutionSpace, class MemorySpace>
void packing_step(const ExecutionSpace& exec, const PackingParams& p, double L, const VectorView<MemorySpace>& x,
                  const VectorView<MemorySpace>& u, const VectorView<MemorySpace>& grad) {
  const int n = static_cast<int>(x.extent(0));
  const double damp = 1.0 / (1.0 + p.zeta * p.dt);  // implicit damping: stable for any zeta dt
  const double beta_dt = p.beta * p.dt, dt = p.dt;
  Kokkos::parallel_for(
      "sph::packing_step", Kokkos::RangePolicy<ExecutionSpace>(exec, 0, n), KOKKOS_LAMBDA(const int i) {
        for (int a = 0; a < 3; ++a) {
          const double ua = (u(i, a) - beta_dt * grad(i, a)) * damp;
          u(i, a) = ua;
          double xa = x(i, a) + dt * ua;
          xa -= L * math::floor((xa + 0.5 * L) / L);
          x(i, a) = xa;
        }
      });
}

}  // namespace sph
