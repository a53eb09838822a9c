// Device-callable math that compiles against Kokkos 3.4 (Kokkos::Experimental::) and 4.x (Kokkos::).
#pragma once

#include <Kokkos_Core.hpp>

#if defined(__SSE2__) && !defined(__CUDA_ARCH__) && !defined(__HIP_DEVICE_COMPILE__) && !defined(SPHSHEAR_NO_SSE_SELECT)
#include <emmintrin.h>
#define SPHSHEAR_SSE_SELECT 1
#endif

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
KOKKOS_INLINE_FUNCTION double floor(double x) { return SPHSHEAR_KOKKOS_MATH::floor(x); }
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

// Branch-free forms for the pair loops, where the tests are unpredictable (a pair inside or outside q = 1,
// across a box face or not). The compiler may otherwise turn the conditional into a jump around the work
// it guards; on x86 hosts these use the SSE compare-and-mask and max instructions, elsewhere (GPUs predicate
// selects anyway) the plain expressions. Both give the same bits as the expressions in the comments, for
// every input including NaN and signed zeros.
// max(a, b) = a < b ? b : a
KOKKOS_INLINE_FUNCTION double max_nb(double a, double b) {
#ifdef SPHSHEAR_SSE_SELECT
  return _mm_cvtsd_f64(_mm_max_sd(_mm_set_sd(b), _mm_set_sd(a)));  // b > a ? b : a
#else
  return a < b ? b : a;
#endif
}
// x > t ? y : 0.0
KOKKOS_INLINE_FUNCTION double if_greater(double x, double t, double y) {
#ifdef SPHSHEAR_SSE_SELECT
  return _mm_cvtsd_f64(_mm_and_pd(_mm_cmpgt_sd(_mm_set_sd(x), _mm_set_sd(t)), _mm_set_sd(y)));
#else
  return x > t ? y : 0.0;
#endif
}
// x < t ? y : 0.0
KOKKOS_INLINE_FUNCTION double if_less(double x, double t, double y) {
#ifdef SPHSHEAR_SSE_SELECT
  return _mm_cvtsd_f64(_mm_and_pd(_mm_cmplt_sd(_mm_set_sd(x), _mm_set_sd(t)), _mm_set_sd(y)));
#else
  return x < t ? y : 0.0;
#endif
}

}  // namespace sph::math
