// Device-callable math that compiles against Kokkos 3.4 (Kokkos::Experimental::) and 4.x (Kokkos::).
#pragma once

#include <Kokkos_Core.hpp>

namespace sph::math {

#if KOKKOS_VERSION >= 40000
#define SPHSHEAR_KOKKOS_MATH Kokkos
#else
#define SPHSHEAR_KOKKOS_MATH Kokkos::Experimental
#endif

KOKKOS_INLINE_FUNCTION double sqrt(double x) { return SPHSHEAR_KOKKOS_MATH::sqrt(x); }
KOKKOS_INLINE_FUNCTION double pow(double x, double y) { return SPHSHEAR_KOKKOS_MATH::pow(x, y); }
KOKKOS_INLINE_FUNCTION double fabs(double x) { return SPHSHEAR_KOKKOS_MATH::fabs(x); }
KOKKOS_INLINE_FUNCTION double log(double x) { return SPHSHEAR_KOKKOS_MATH::log(x); }
KOKKOS_INLINE_FUNCTION double log1p(double x) { return SPHSHEAR_KOKKOS_MATH::log1p(x); }
KOKKOS_INLINE_FUNCTION double expm1(double x) { return SPHSHEAR_KOKKOS_MATH::expm1(x); }
KOKKOS_INLINE_FUNCTION double floor(double x) { return SPHSHEAR_KOKKOS_MATH::floor(x); }
KOKKOS_INLINE_FUNCTION double cos(double x) { return SPHSHEAR_KOKKOS_MATH::cos(x); }
KOKKOS_INLINE_FUNCTION double sin(double x) { return SPHSHEAR_KOKKOS_MATH::sin(x); }
// Round to nearest, ties to even (the default rounding mode): the minimum-image shift of a pair vector.
KOKKOS_INLINE_FUNCTION double rint(double x) { return SPHSHEAR_KOKKOS_MATH::nearbyint(x); }
KOKKOS_INLINE_FUNCTION bool isfinite(double x) {
  // x - x is 0 for finite x and NaN for +-Inf and NaN.
  return (x - x) == 0.0;
}

#undef SPHSHEAR_KOKKOS_MATH

template <class T>
KOKKOS_INLINE_FUNCTION constexpr T min(T a, T b) { return b < a ? b : a; }
template <class T>
KOKKOS_INLINE_FUNCTION constexpr T max(T a, T b) { return a < b ? b : a; }

}  // namespace sph::math
