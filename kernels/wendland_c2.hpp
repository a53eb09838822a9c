// The Wendland C2 kernel in 3-D (Wendland 1995; Dehnen & Aly 2012, MNRAS 425, 1068, Table 1) with the same
// support as the cubic spline, 2h: W(r, h) = f(q) / h^3, q = r/h,
//   f(q) = 21 / (16 pi) (1 - q/2)^4 (1 + 2q) on [0, 2], 0 beyond,
// normalised in 3-D. Positive Fourier transform: no pairing instability at any h/s (Dehnen & Aly 2012).
// The input choice fluid.kernel = "wendland_c2" (kernels/pair_model.hpp).
#pragma once

#include <Kokkos_Core.hpp>

#include "math.hpp"

namespace sph {

struct WendlandC2 {
  static constexpr const char* name = "wendland_c2";
  static constexpr double norm = 0.4177817256162253;  // 21 / (16 pi)

  // max(x, 0) without a jump (as CubicSpline::positive_part).
  KOKKOS_INLINE_FUNCTION static double positive_part(double x) { return 0.5 * (x + math::fabs(x)); }
  // f(q) with a = max(1 - q/2, 0): a^4 (1 + 2q) 21 / (16 pi).
  KOKKOS_INLINE_FUNCTION static double f(double q) {
    const double a = positive_part(1.0 - 0.5 * q);
    const double a2 = a * a;
    return norm * (a2 * a2) * (1.0 + 2.0 * q);
  }
  // df/dq = 21 / (16 pi) d[a^4 (1 + 2q)]/dq = 21 / (16 pi) 2 a^3 (a - 1 - 2q) = -5 q a^3 21 / (16 pi) on [0, 2].
  KOKKOS_INLINE_FUNCTION static double df(double q) {
    const double a = positive_part(1.0 - 0.5 * q);
    return -5.0 * norm * q * (a * a * a);
  }
  KOKKOS_INLINE_FUNCTION static double W(double r, double h) { return W_inv(r, 1.0 / h); }
  KOKKOS_INLINE_FUNCTION static double W_inv(double r, double ih) { return f(r * ih) * ih * ih * ih; }
};

}  // namespace sph
