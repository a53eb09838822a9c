// View aliases of sphshear. Memory space is a template parameter; the layout follows it (FieldLayout:
// LayoutRight on host, LayoutLeft on CUDA/HIP: the three components of a vector are then apart by N, so
// consecutive particles are consecutive in memory for each component and GPU loads coalesce).
#pragma once

#include <type_traits>

#include <Kokkos_Core.hpp>

namespace sph {

// The layout of the engine's Views of more than one index in memory space M: LayoutRight in the host's own
// space, LayoutLeft in any other (the default of the CUDA and HIP spaces, and the tests' emulated device of
// src/device_emulation.hpp, so that it runs the devices' layout).
template <class M>
using FieldLayout =
    std::conditional_t<std::is_same<M, Kokkos::HostSpace>::value, Kokkos::LayoutRight, Kokkos::LayoutLeft>;

template <class M> using ScalarView = Kokkos::View<double*, M>;
template <class M> using VectorView = Kokkos::View<double* [3], FieldLayout<M>, M>;
template <class M> using IndexView = Kokkos::View<int*, M>;
template <class M> using CountView = Kokkos::View<int*, M>;
// A pair list's rows (particle x entry) and its kept pair geometry (particle x component x entry).
template <class M> using RowsView = Kokkos::View<int**, FieldLayout<M>, M>;
template <class M> using RowGeometryView = Kokkos::View<double***, FieldLayout<M>, M>;

// A 3x3 tensor as plain data, usable inside kernels and reducers (row-major: t[3*a + b] = T_ab).
struct Tensor3 {
  double t[9];
  KOKKOS_INLINE_FUNCTION Tensor3() : t{} {}
  KOKKOS_INLINE_FUNCTION double& operator()(int a, int b) { return t[3 * a + b]; }
  KOKKOS_INLINE_FUNCTION double operator()(int a, int b) const { return t[3 * a + b]; }
  KOKKOS_INLINE_FUNCTION void add_outer(const double u[3], const double v[3], double w) {
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) t[3 * a + b] += w * u[a] * v[b];
  }
  KOKKOS_INLINE_FUNCTION void operator+=(const Tensor3& o) {
    for (int k = 0; k < 9; ++k) t[k] += o.t[k];
  }
};

}  // namespace sph
