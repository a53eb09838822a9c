// The Tait equation of state (Eq. 5) and the internal energy per mass that it implies.
#pragma once

#include "math.hpp"

namespace sph {

struct TaitEOS {
  double rho0, B, gamma;

  // P = B [(rho/rho0)^gamma - 1].
  KOKKOS_INLINE_FUNCTION double pressure(double rho) const {
    return B * (math::pow(rho / rho0, gamma) - 1.0);
  }
  // e(rho) = (B/rho0) [(rho/rho0)^(gamma-1)/(gamma-1) + rho0/rho - gamma/(gamma-1)], so de/drho = P/rho^2
  // and e(rho0) = 0; sum_i m e(rho_i) is the potential energy whose gradient is the pressure force of Eq. 4.
  // (gamma = 1 is the limit (B/rho0)[ln(rho/rho0) + rho0/rho - 1].)
  KOKKOS_INLINE_FUNCTION double energy_per_mass(double rho) const {
    const double x = rho / rho0;
    if (gamma == 1.0) return (B / rho0) * (math::log(x) + 1.0 / x - 1.0);
    const double g1 = gamma - 1.0;
    return (B / rho0) * (math::pow(x, g1) / g1 + 1.0 / x - gamma / g1);
  }
};

}  // namespace sph
