// Irving–Kirkwood stress of the whole cell (Eq. 7) as pressure tensors, and the other whole-cell sums of a
// sampled state, in one parallel_reduce over particles:
//   sigma^kin  = (1/V) m sum_i c_i (x) c_i,     c_i = v_i - shear_rate x_i e_z (peculiar velocity),
//   sigma^pot  = (1/V) sum_{i<j} r_ij (x) f_ij^pot  = (1/2V) sum_i sum_{j != i} r_ij (x) f_ij^pot,
//   sigma^diss = (1/V) sum_{i<j} r_ij (x) f_ij^diss (likewise).
// The full neighbour list visits every pair twice; r_ij (x) f_ij is symmetric in (i, j), so each visit
// adds half.
#pragma once

#include <Kokkos_Core.hpp>

#include "cell_list.hpp"
#include "forces.hpp"
#include "reducer.hpp"
#include "types.hpp"

namespace sph {

struct StateSums {
  Tensor3 kinetic, potential, dissipative;  // sums before the 1/V
  double density = 0.0;                     // sum_i rho_i
  double pressure = 0.0;                    // sum_i P_i
  double kinetic_energy_peculiar = 0.0;     // sum_i m |c_i|^2 / 2
  double internal_energy = 0.0;             // sum_i m e(rho_i)
  double dissipation = 0.0;                 // -sum_{i<j} v_ij . f_ij^diss >= 0 (power lost to viscosity)
  double momentum_peculiar[3] = {0.0, 0.0, 0.0};  // sum_i m c_i

  KOKKOS_INLINE_FUNCTION StateSums() {}
  KOKKOS_INLINE_FUNCTION void join(const StateSums& o) {
    kinetic += o.kinetic;
    potential += o.potential;
    dissipative += o.dissipative;
    density += o.density;
    pressure += o.pressure;
    kinetic_energy_peculiar += o.kinetic_energy_peculiar;
    internal_energy += o.internal_energy;
    dissipation += o.dissipation;
    for (int a = 0; a < 3; ++a) momentum_peculiar[a] += o.momentum_peculiar[a];
  }
};

// Sums of a state (x, v, rho, P on the same time); the pair forces are recomputed from this v, so the
// dissipative stress belongs to the synchronised state, not to the integrator's predicted velocity.
template <class ExecutionSpace, class MemorySpace, class Box>
StateSums reduce_state(const ExecutionSpace& exec, const Box& box, const SPHParams& params, double shear_rate,
                       const VectorView<MemorySpace>& x, const VectorView<MemorySpace>& v,
                       const ScalarView<MemorySpace>& rho, const ScalarView<MemorySpace>& pressure,
                       const NeighborList<MemorySpace>& list) {
  const int n = static_cast<int>(x.extent(0));
  const NeighborList<MemorySpace> nl = list;
  const SPHParams p = params;
  StateSums result;
  Kokkos::parallel_reduce(
      "sph::stress", Kokkos::RangePolicy<ExecutionSpace>(exec, 0, n),
      KOKKOS_LAMBDA(const int i, StateSums& s) {
        const double c[3] = {v(i, 0), v(i, 1), v(i, 2) - shear_rate * x(i, 0)};
        s.kinetic.add_outer(c, c, p.mass);
        s.kinetic_energy_peculiar += 0.5 * p.mass * (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]);
        for (int a = 0; a < 3; ++a) s.momentum_peculiar[a] += p.mass * c[a];
        const double rho_i = rho(i), P_i = pressure(i);
        s.density += rho_i;
        s.pressure += P_i;
        s.internal_energy += p.mass * p.eos.energy_per_mass(rho_i);
        for (int k = 0; k < nl.count(i); ++k) {
          const int j = nl.neighbor(i, k);
          double d[3] = {x(i, 0) - x(j, 0), x(i, 1) - x(j, 1), x(i, 2) - x(j, 2)};
          double dv[3] = {v(i, 0) - v(j, 0), v(i, 1) - v(j, 1), v(i, 2) - v(j, 2)};
          box.minimum_image(d, dv);
          const PairTerms t = pair_terms(p, d, dv, rho_i, rho(j), P_i, pressure(j));
          s.potential.add_outer(d, t.f_pot, 0.5);
          s.dissipative.add_outer(d, t.f_diss, 0.5);
          s.dissipation -= 0.5 * (dv[0] * t.f_diss[0] + dv[1] * t.f_diss[1] + dv[2] * t.f_diss[2]);
        }
      },
      JoinReducer<StateSums, Kokkos::HostSpace>(result));
  exec.fence();
  return result;
}

}  // namespace sph
