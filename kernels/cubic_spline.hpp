// The cubic spline kernel of Eq. 3: W(r, h) = f(q) / h^3, q = r/h, support 2h, normalised in 3-D.
#pragma once

#include <Kokkos_Core.hpp>

#include "math.hpp"

namespace sph {

struct CubicSpline {
  static constexpr const char* name = "cubic_spline";  // fluid.kernel (kernels/pair_model.hpp)
  static constexpr double inv_4pi = 0.079577471545947667884;  // 1 / (4 pi)

  // max(x, 0) as (x + |x|) / 2: the same value for every finite x (2x and the halving are exact), with no
  // comparison the compiler could turn into a jump. A jump would be mispredicted about every other pair in
  // the loops below (q > 1 for about half of the pairs, q > 2 for a third of a stored list's entries).
  KOKKOS_INLINE_FUNCTION static double positive_part(double x) { return 0.5 * (x + math::fabs(x)); }
  // f(q) = [(2-q)^3 - 4(1-q)^3] / (4 pi) on [0, 1], (2-q)^3 / (4 pi) on (1, 2), 0 beyond; written with
  // a = max(2-q, 0) and b = max(1-q, 0) as one branch-free expression. Same values as the piecewise form:
  // on (1, 2) subtracting 4 b^3 = 0 is exact.
  KOKKOS_INLINE_FUNCTION static double f(double q) {
    const double a = positive_part(2.0 - q), b = positive_part(1.0 - q);
    return inv_4pi * (a * a * a - 4.0 * b * b * b);
  }
  // df/dq = [-3(2-q)^2 + 12(1-q)^2] / (4 pi) on [0, 1], -3(2-q)^2 / (4 pi) on (1, 2), 0 beyond.
  KOKKOS_INLINE_FUNCTION static double df(double q) {
    const double a = positive_part(2.0 - q), b = positive_part(1.0 - q);
    return inv_4pi * (-3.0 * a * a + 12.0 * b * b);
  }
  KOKKOS_INLINE_FUNCTION static double W(double r, double h) { return W_inv(r, 1.0 / h); }
  // The same from ih = 1/h (pair loops compute it once, outside the loop).
  KOKKOS_INLINE_FUNCTION static double W_inv(double r, double ih) { return f(r * ih) * ih * ih * ih; }
  // Distances below r_floor_over_h h are taken as r_floor_over_h h in the gradient: f'(q)/q tends to
  // -12 / (4 pi) as q -> 0, so the gradient factor stays finite (and within 1e-7 of its limit) for coincident
  // particles, where f'(q)/q would be 0/0. Pairs of a valid state are never that close (packing refuses a
  // collapsed start); the floor changes no bit of any pair farther apart.
  static constexpr double r_floor_over_h = 1e-9;
  // grad W_ij = r_ij f'(q) / (r_ij h^4): this returns the scalar f'(q) / (r h^4) that multiplies r_ij.
  KOKKOS_INLINE_FUNCTION static double grad_factor(double r, double h) {
    const double ih = 1.0 / h;
    const double rf = math::max(r, r_floor_over_h * h);
    return df(rf * ih) / rf * ih * ih * ih * ih;
  }
};

}  // namespace sph
