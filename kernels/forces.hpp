// Pair forces of the SPH momentum equation: the pressure force of Eq. 4 and the Cleary viscous force of
// Eq. 6, as a pointwise pair function, and the gather loop that sums them into accelerations.
#pragma once

#include <Kokkos_Core.hpp>

#include "cell_list.hpp"
#include "cubic_spline.hpp"
#include "sph_params.hpp"
#include "types.hpp"

namespace sph {

// Everything about one pair (i, j): d = r_ij and dv = v_ij of the nearest image (Lees–Edwards applied).
struct PairTerms {
  double f_pot[3];   // f_ij^pot  = -m^2 (P_i/rho_i^2 + P_j/rho_j^2) grad W_ij
  double f_diss[3];  // f_ij^diss = m^2 eta0 xi / (2 rho_i rho_j) (v_ij . r_ij)/(r_ij^2 + eps h^2) grad W_ij
};

KOKKOS_INLINE_FUNCTION PairTerms pair_terms(const SPHParams& p, const double d[3], const double dv[3],
                                            double rho_i, double rho_j, double P_i, double P_j) {
  const double r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
  const double g = CubicSpline::grad_factor(math::sqrt(r2), p.h);  // grad W_ij = g d
  const double m2 = p.mass * p.mass;
  const double a_pot = -m2 * (P_i / (rho_i * rho_i) + P_j / (rho_j * rho_j)) * g;
  const double vr = dv[0] * d[0] + dv[1] * d[1] + dv[2] * d[2];
  const double a_diss = m2 * p.eta0 * p.xi / (2.0 * rho_i * rho_j) * vr / (r2 + p.epsilon * p.h * p.h) * g;
  PairTerms t;
  for (int a = 0; a < 3; ++a) {
    t.f_pot[a] = a_pot * d[a];
    t.f_diss[a] = a_diss * d[a];
  }
  return t;
}

// a_i = (1/m) sum_j (f_ij^pot + f_ij^diss), with velocities v (the predicted velocity in the integrator).
template <class ExecutionSpace, class MemorySpace, class Box>
void compute_accelerations(const ExecutionSpace& exec, const Box& box, const SPHParams& params,
                           const VectorView<MemorySpace>& x, const VectorView<MemorySpace>& v,
                           const ScalarView<MemorySpace>& rho, const ScalarView<MemorySpace>& pressure,
                           const NeighborList<MemorySpace>& list, const VectorView<MemorySpace>& acc) {
  const int n = static_cast<int>(x.extent(0));
  const NeighborList<MemorySpace> nl = list;
  const SPHParams p = params;
  const double inv_m = 1.0 / params.mass;
  Kokkos::parallel_for(
      "sph::forces", Kokkos::RangePolicy<ExecutionSpace>(exec, 0, n), KOKKOS_LAMBDA(const int i) {
        double f[3] = {0.0, 0.0, 0.0};
        const double rho_i = rho(i), P_i = pressure(i);
        for (int k = 0; k < nl.count(i); ++k) {
          const int j = nl.neighbor(i, k);
          double d[3] = {x(i, 0) - x(j, 0), x(i, 1) - x(j, 1), x(i, 2) - x(j, 2)};
          double dv[3] = {v(i, 0) - v(j, 0), v(i, 1) - v(j, 1), v(i, 2) - v(j, 2)};
          box.minimum_image(d, dv);
          const PairTerms t = pair_terms(p, d, dv, rho_i, rho(j), P_i, pressure(j));
          for (int a = 0; a < 3; ++a) f[a] += t.f_pot[a] + t.f_diss[a];
        }
        for (int a = 0; a < 3; ++a) acc(i, a) = f[a] * inv_m;
      });
}

}  // namespace sph
