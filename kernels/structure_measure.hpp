// The structure of one cell (docs/physics.md §11): the pair correlation g(r) on the kernel support, the
// Steinhardt bond-orientational order l = 6 (per particle q6_i, global Q6, coordination) and the order of
// layers of constant x (the planes that slide past each other under the shear). One launch over a full
// neighbour list gathers the pair terms, one more the layer modes; the host turns the sums into a
// StructureSample (compute_structure, src/engine/structure_compute.hpp).
//
// Pair vectors are the box's nearest images (kernels/pair_geometry.hpp), so the box decides the geometry: a
// LeesEdwardsBox for a sheared state (its offset delta; the velocity jump plays no part), a PeriodicBox for
// one at rest. The cell list handles both (build_neighbor_list, kernels/cell_list.hpp). Positions must lie in
// the box [-L/2, L/2)^3, and the list range max(2h, q6_cutoff s) below L/2, so that one image of each pair at
// most is within it. The pair counts come out the same on every backend and thread count; the bond-order
// sums are reduced in the backend's order, so they agree to round-off, not bit for bit.
#pragma once

#include <cstdint>

#include <Kokkos_Core.hpp>
#include <Kokkos_ScatterView.hpp>

#include "cell_list.hpp"
#include "math.hpp"
#include "reducer.hpp"
#include "types.hpp"

namespace sph {

// ---- Pointwise: spherical harmonics of degree 6 ----

// Y_6m of the unit vector u for m = 0 .. 6 (Y_6,-m = (-1)^m conj(Y_6m)), with the Condon–Shortley phase, as
// std::sph_legendre(6, m, theta) e^(i m phi) with theta the polar angle from z:
//   Y_6m = K_m P_6^m(cos theta) e^(i m phi),  K_m = sqrt(13/(4 pi) (6 - m)!/(6 + m)!),
//   P_6^m(c) = (-1)^m (1 - c^2)^(m/2) d^m P_6/dc^m(c),  P_6(c) = (231 c^6 - 315 c^4 + 105 c^2 - 5)/16,
// and sin(theta)^m e^(i m phi) = (u_x + i u_y)^m, so neither an angle nor sin(theta) is needed:
//   Y_6m = (-1)^m K_m D_m(u_z) (u_x + i u_y)^m with D_m = d^m P_6/dc^m:
//   D_0 = (231 c^6 - 315 c^4 + 105 c^2 - 5)/16   D_1 = (21/8) c (33 c^4 - 30 c^2 + 5)
//   D_2 = (21/8) (165 c^4 - 90 c^2 + 5)          D_3 = (315/2) c (11 c^2 - 3)
//   D_4 = (945/2) (11 c^2 - 1)                   D_5 = 10395 c          D_6 = 10395
KOKKOS_INLINE_FUNCTION void spherical_harmonics_6(const double u[3], double re[7], double im[7]) {
  // K_m = sqrt(13/(4 pi) (6 - m)!/(6 + m)!), m = 0 .. 6.
  constexpr double K[7] = {1.017107236282054814925e+0, 1.569430538290060104395e-1, 2.481487565210345666921e-2,
                           4.135812608683909444869e-3, 7.550926197968212224717e-4, 1.609862874555168736164e-4,
                           4.647273819914057017537e-5};
  const double c = u[2], c2 = c * c, c4 = c2 * c2;
  const double D[7] = {(231.0 * c4 * c2 - 315.0 * c4 + 105.0 * c2 - 5.0) / 16.0,
                       (21.0 / 8.0) * c * (33.0 * c4 - 30.0 * c2 + 5.0),
                       (21.0 / 8.0) * (165.0 * c4 - 90.0 * c2 + 5.0),
                       (315.0 / 2.0) * c * (11.0 * c2 - 3.0),
                       (945.0 / 2.0) * (11.0 * c2 - 1.0),
                       10395.0 * c,
                       10395.0};
  double wr = 1.0, wi = 0.0;  // (u_x + i u_y)^m
  for (int m = 0; m <= 6; ++m) {
    const double a = (m % 2 == 0 ? K[m] : -K[m]) * D[m];
    re[m] = a * wr;
    im[m] = a * wi;
    const double next_r = wr * u[0] - wi * u[1];
    wi = wr * u[1] + wi * u[0];
    wr = next_r;
  }
}

// sum_m |q_m|^2 over m = -6 .. 6 from q_0 .. q_6 of a sum of Y_6m: |q_-m| = |q_m|.
KOKKOS_INLINE_FUNCTION double sum_m_norm2(const double re[7], const double im[7]) {
  double s = re[0] * re[0] + im[0] * im[0];
  for (int m = 1; m <= 6; ++m) s += 2.0 * (re[m] * re[m] + im[m] * im[m]);
  return s;
}

// 4 pi / 13.
inline constexpr double kFourPiOver13 = 9.666438934122440733731e-1;

// ---- The pair launch ----

// The sums of the bond-orientational order over the particles (a reduction value).
struct BondOrderSums {
  double q_re[7], q_im[7];   // sum_i sum_j Y_6m(r_ij hat), m = 0 .. 6
  double q6_sum;             // sum of q6_i over the particles with neighbours
  std::int64_t bonds;        // sum_i n_i
  std::int64_t bonded;       // particles with n_i > 0
  KOKKOS_INLINE_FUNCTION BondOrderSums() : q_re{}, q_im{}, q6_sum(0.0), bonds(0), bonded(0) {}
  KOKKOS_INLINE_FUNCTION void join(const BondOrderSums& o) {
    for (int m = 0; m <= 6; ++m) {
      q_re[m] += o.q_re[m];
      q_im[m] += o.q_im[m];
    }
    q6_sum += o.q6_sum;
    bonds += o.bonds;
    bonded += o.bonded;
  }
};

// The histogram of g(r) in memory space M, updated through a ScatterView (duplicated on host backends,
// atomic on devices).
template <class ExecutionSpace, class MemorySpace>
using PairHistogram = Kokkos::View<std::int64_t*, Kokkos::LayoutRight, Kokkos::Device<ExecutionSpace, MemorySpace>>;

// One pass over the full list: every ordered pair (i, j) at r < r_max adds 1 to its bin of `histogram`
// (r_max / bins wide); the pairs at 0 < r < q6_range make the neighbours of the bond order. Returns the bond
// sums (on the host).
template <class ExecutionSpace, class MemorySpace, class Box>
BondOrderSums structure_pair_sums(const ExecutionSpace& exec, const Box& box, const VectorView<MemorySpace>& x,
                                  const NeighborList<MemorySpace>& list, const double r_max, const double q6_range,
                                  const PairHistogram<ExecutionSpace, MemorySpace>& histogram) {
  static_assert(Kokkos::SpaceAccessibility<ExecutionSpace, MemorySpace>::accessible,
                "structure_pair_sums: the execution space cannot access the particle memory");
  const int n = static_cast<int>(x.extent(0));
  const int bins = static_cast<int>(histogram.extent(0));
  // Local copies for lambda capture.
  const auto counts = list.counts;
  const auto neighbors = list.neighbors;
  const double r_max2 = r_max * r_max, inv_dr = bins / r_max, q6_range2 = q6_range * q6_range;
  Kokkos::Experimental::ScatterView<std::int64_t*, Kokkos::LayoutRight, Kokkos::Device<ExecutionSpace, MemorySpace>>
      scatter(histogram);
  BondOrderSums total;
  Kokkos::parallel_reduce(
      "sph::structure_pairs", Kokkos::RangePolicy<ExecutionSpace>(exec, 0, n),
      KOKKOS_LAMBDA(const int i, BondOrderSums& sums) {
        auto hist = scatter.access();
        double q_re[7] = {}, q_im[7] = {};
        int n_i = 0;
        const double xi = x(i, 0), yi = x(i, 1), zi = x(i, 2);
        const int count = counts(i);
        for (int q = 0; q < count; ++q) {
          const int j = neighbors(i, q);
          double d[3] = {xi - x(j, 0), yi - x(j, 1), zi - x(j, 2)};
          box.minimum_image(d);
          const double r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
          if (!(r2 < r_max2) && !(r2 < q6_range2)) continue;
          const double r = math::sqrt(r2);
          if (r2 < r_max2) {
            const int b = static_cast<int>(r * inv_dr);
            if (b < bins) hist(b) += 1;  // (r a rounding below r_max can give b = bins)
          }
          if (r2 < q6_range2 && r2 > 0.0) {  // a coincident pair has no bond direction
            const double inv_r = 1.0 / r;
            const double u[3] = {d[0] * inv_r, d[1] * inv_r, d[2] * inv_r};
            double y_re[7], y_im[7];
            spherical_harmonics_6(u, y_re, y_im);
            for (int m = 0; m <= 6; ++m) {
              q_re[m] += y_re[m];
              q_im[m] += y_im[m];
            }
            ++n_i;
          }
        }
        if (n_i > 0) {
          sums.q6_sum += math::sqrt(kFourPiOver13 * sum_m_norm2(q_re, q_im)) / n_i;
          sums.bonded += 1;
          sums.bonds += n_i;
          for (int m = 0; m <= 6; ++m) {
            sums.q_re[m] += q_re[m];
            sums.q_im[m] += q_im[m];
          }
        }
      },
      JoinReducer<BondOrderSums, Kokkos::HostSpace>(total));
  auto into = histogram;  // (contribute takes a non-const View)
  Kokkos::Experimental::contribute(exec, into, scatter);
  exec.fence();
  return total;
}

// ---- The layer launch ----

// psi(n) = |(1/N) sum_j exp(2 pi i n x_j / L)| for n = 1 .. psi.extent(0): one team per mode.
template <class ExecutionSpace, class MemorySpace>
void layer_spectrum(const ExecutionSpace& exec, const VectorView<MemorySpace>& x, const double L,
                    const ScalarView<MemorySpace>& psi) {
  static_assert(Kokkos::SpaceAccessibility<ExecutionSpace, MemorySpace>::accessible,
                "layer_spectrum: the execution space cannot access the particle memory");
  using Policy = Kokkos::TeamPolicy<ExecutionSpace>;
  const int n = static_cast<int>(x.extent(0));
  const int modes = static_cast<int>(psi.extent(0));
  const double two_pi_over_L = 2.0 * 3.14159265358979323846 / L;
  Kokkos::parallel_for(
      "sph::structure_layers", Policy(exec, modes, Kokkos::AUTO),
      KOKKOS_LAMBDA(const typename Policy::member_type& team) {
        const int mode = team.league_rank();
        const double k = (mode + 1) * two_pi_over_L;
        double re = 0.0, im = 0.0;
        Kokkos::parallel_reduce(
            Kokkos::TeamThreadRange(team, n), [&](const int j, double& c) { c += math::cos(k * x(j, 0)); }, re);
        Kokkos::parallel_reduce(
            Kokkos::TeamThreadRange(team, n), [&](const int j, double& s) { s += math::sin(k * x(j, 0)); }, im);
        Kokkos::single(Kokkos::PerTeam(team), [&]() { psi(mode) = math::sqrt(re * re + im * im) / n; });
      });
}
}  // namespace sph
