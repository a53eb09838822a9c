// Velocity Verlet for velocity-dependent forces (docs/physics.md), as three small kernels:
//   kick:  out = in + a dt/2 (the half kick, the predictor v~ and the final kick are all this one);
//   drift: r += v_half dt, then Lees–Edwards remap of the particles that crossed an x face (their z shifts by
//          -+delta and every velocity-like field they carry by -+shear_rate L in z), and periodic wrap of y, z.
#pragma once

#include <Kokkos_Core.hpp>

#include "math.hpp"
#include "types.hpp"

namespace sph {

template <class ExecutionSpace, class MemorySpace>
void kick(const ExecutionSpace& exec, const VectorView<MemorySpace>& out, const VectorView<MemorySpace>& in,
          const VectorView<MemorySpace>& acc, double half_dt) {
  const int n = static_cast<int>(in.extent(0));
  Kokkos::parallel_for(
      "sph::kick", Kokkos::RangePolicy<ExecutionSpace>(exec, 0, n), KOKKOS_LAMBDA(const int i) {
        for (int a = 0; a < 3; ++a) out(i, a) = in(i, a) + acc(i, a) * half_dt;
      });
}

// The Lees–Edwards wrap of a drifted position into [-L/2, L/2)^3: offset delta at the new time and the
// velocity jump shear_rate L. The half-step velocity is the only velocity-like field alive at the drift
// (the predictor is formed from it afterwards), so it is the one remapped.
struct LeesEdwardsRemap {
  double L, offset, jump;
  KOKKOS_INLINE_FUNCTION double wrap_count(double coordinate) const {
    return math::floor((coordinate + 0.5 * L) / L);
  }
};

template <class ExecutionSpace, class MemorySpace>
void drift_and_remap(const ExecutionSpace& exec, const VectorView<MemorySpace>& x, const VectorView<MemorySpace>& v,
                     double dt, const LeesEdwardsRemap remap) {
  const int n = static_cast<int>(x.extent(0));
  Kokkos::parallel_for(
      "sph::drift", Kokkos::RangePolicy<ExecutionSpace>(exec, 0, n), KOKKOS_LAMBDA(const int i) {
        double r[3] = {x(i, 0) + v(i, 0) * dt, x(i, 1) + v(i, 1) * dt, x(i, 2) + v(i, 2) * dt};
        const double k = remap.wrap_count(r[0]);  // +1: left through +x, -1: through -x
        if (k != 0.0) {
          r[0] -= k * remap.L;
          r[2] -= k * remap.offset;
          v(i, 2) -= k * remap.jump;
        }
        r[1] -= remap.L * remap.wrap_count(r[1]);
        r[2] -= remap.L * remap.wrap_count(r[2]);
        for (int a = 0; a < 3; ++a) x(i, a) = r[a];
      });
}

}  // namespace sph
