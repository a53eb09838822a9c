// The Tait equation of state (Eq. 5) and the internal energy per mass that it implies.
#pragma once

#include "math.hpp"

namespace sph {

struct TaitEOS {
  double rho0, B, gamma;

  // P = B [(rho/rho0)^gamma - 1], computed as B E_gamma(delta) with delta = (rho - rho0)/rho0 and
  // E_m(delta) = (1 + delta)^m - 1, without forming (1 + delta)^m: near rho0, where P is small against B,
  // pow(rho/rho0, gamma) - 1 would cancel (relative error about 1e-16 / |gamma delta|, 1e-7 at
  // delta = 1e-9). For a whole gamma (the paper's 7) by squaring, E_2m = E_m (2 + E_m) and
  // E_m+1 = E_m + delta (1 + E_m), whose terms never cancel; otherwise expm1(gamma log1p(delta)). Both keep
  // the relative error of P at a few 1e-16 (tests/test_kernels.cpp) and cost less than pow.
  KOKKOS_INLINE_FUNCTION double pressure(double rho) const {
    const double delta = (rho - rho0) / rho0;
    const int n = static_cast<int>(gamma);
    if (static_cast<double>(n) != gamma || n < 1) return B * math::expm1(gamma * math::log1p(delta));
    int top = 0;  // the highest set bit of n
    while ((n >> (top + 1)) != 0) ++top;
    double e = delta;  // E_1
    for (int bit = top - 1; bit >= 0; --bit) {
      e = e * (2.0 + e);
      if ((n >> bit) & 1) e = e + delta * (1.0 + e);
    }
    return B * e;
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
