// Velocity Verlet for velocity-dependent forces (docs/physics.md). The step is four launches over the batch
// (six with half neighbour lists, where density and forces are each a pair launch and a per-particle one),
// and the filter of the pair list when it is due:
//   kick_drift:   v_half = v + a dt/2; r += v_half dt; Lees–Edwards remap of the particles that crossed an x
//                 face (their z shifts by -+delta and the half-step velocity, the only velocity-like field
//                 alive here, by -+shear_rate L in z), and periodic wrap of y, z;
//   displacement (kernels/cell_list.hpp): the tests of the stored neighbour list and of the pair list;
//   density (kernels/density.hpp, after neighbor_filter when the pair list is due): rho, P and the
//                 predictor v~ = v_half + a dt/2;
//   forces:       a(r, v~), then v = v_half + a dt/2 (kernels/forces.hpp).
// Each member uses its own dt, offset delta (at the new time) and jump.
#pragma once

#include <Kokkos_Core.hpp>

#include "batch.hpp"
#include "math.hpp"
#include "types.hpp"

namespace sph {

// Number of box lengths to subtract from a coordinate to bring it into [-L/2, L/2).
KOKKOS_INLINE_FUNCTION double wrap_count(double coordinate, double L) { return math::floor((coordinate + 0.5 * L) / L); }

template <class ExecutionSpace, class MemorySpace>
void kick_drift(const ExecutionSpace& exec, const Batch<MemorySpace>& batch, const Fields<MemorySpace>& f) {
  const Batch<MemorySpace> b = batch;
  const auto x = f.x, v = f.v, a = f.a;
  Kokkos::parallel_for(
      "sph::kick_drift", Kokkos::RangePolicy<ExecutionSpace>(exec, 0, b.work()), KOKKOS_LAMBDA(const int t) {
        const int k = b.member(t), g = b.particle(t);
        const MemberData md = b.members(k);
        const double dt = md.dt, half = 0.5 * dt, L = md.L;
        double u[3], r[3];
        for (int c = 0; c < 3; ++c) {
          u[c] = v(g, c) + a(g, c) * half;
          r[c] = x(g, c) + u[c] * dt;
        }
        const double w = wrap_count(r[0], L);  // +1: left through +x, -1: through -x
        if (w != 0.0) {
          r[0] -= w * L;
          r[2] -= w * md.offset;
          u[2] -= w * md.jump;
        }
        r[1] -= L * wrap_count(r[1], L);
        r[2] -= L * wrap_count(r[2], L);
        for (int c = 0; c < 3; ++c) {
          x(g, c) = r[c];
          v(g, c) = u[c];
        }
      });
}

}  // namespace sph
