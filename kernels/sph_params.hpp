// Parameters of the SPH operators, as plain data that kernels copy by value.
#pragma once

#include "eos.hpp"

namespace sph {

struct SPHParams {
  double mass;     // m = rho0 s^3
  double h;        // smoothing length
  double eta0;     // dynamic viscosity
  double xi;       // Cleary coefficient
  double epsilon;  // regulariser of the Cleary term
  TaitEOS eos;
  KOKKOS_INLINE_FUNCTION double cutoff() const { return 2.0 * h; }
};

}  // namespace sph
