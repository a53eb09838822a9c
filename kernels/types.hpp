// View aliases of sphshear. Memory space is a template parameter; the layout follows it (FieldLayout:
// LayoutRight on host, LayoutLeft on CUDA/HIP: the three components of a vector are then apart by N, so
// consecutive particles are consecutive in memory for each component and GPU loads coalesce).
#pragma once

#include <cstddef>
#include <type_traits>

#include <Kokkos_Core.hpp>

#include "backend.hpp"

namespace sph {

// The layout of the engine's Views of more than one index in memory space M: LayoutRight in the host's own
// space, LayoutLeft in any other (the default of the CUDA and HIP spaces, and the tests' emulated device of
// src/engine/device_emulation.hpp, so that it runs the devices' layout).
template <class M>
using FieldLayout =
    std::conditional_t<kHostMemory<M>, Kokkos::LayoutRight, Kokkos::LayoutLeft>;

template <class M> using ScalarView = Kokkos::View<double*, M>;
template <class M> using VectorView = Kokkos::View<double* [3], FieldLayout<M>, M>;
template <class M> using IndexView = Kokkos::View<int*, M>;
template <class M> using CountView = Kokkos::View<int*, M>;
// A pair list's rows (particle x entry) and its kept pair geometry (particle x component x entry).
template <class M> using RowsView = Kokkos::View<int**, FieldLayout<M>, M>;
template <class M> using RowGeometryView = Kokkos::View<double***, FieldLayout<M>, M>;

// Particle fields as the pair terms read them (kernels/pair_loop.hpp): in the host's own memory through the
// data pointer (LayoutRight: component a of particle j at 3 j + a; entry q of component c of row g's kept
// geometry at c stride + q of the row), elsewhere through the View. The host's vectorised pair loops measured
// 1.6x slower in the force pass, 1.15x in the density pass, through the Views' accessors (Kokkos 3.4, GCC 12).
template <class M>
struct VectorRead {
  const VectorView<M>& view;
  const double* p;
  KOKKOS_INLINE_FUNCTION explicit VectorRead(const VectorView<M>& v) : view(v), p(v.data()) {}
  KOKKOS_FORCEINLINE_FUNCTION double operator()(const int j, const int a) const {
    if constexpr (kHostMemory<M>)
      return p[3 * j + a];
    else
      return view(j, a);
  }
};
template <class M>
struct ScalarRead {
  const ScalarView<M>& view;
  const double* p;
  KOKKOS_INLINE_FUNCTION explicit ScalarRead(const ScalarView<M>& v) : view(v), p(v.data()) {}
  KOKKOS_FORCEINLINE_FUNCTION double operator()(const int j) const {
    if constexpr (kHostMemory<M>)
      return p[j];
    else
      return view(j);
  }
};
// Row g of a pair list's kept geometry (NeighborList::geometry; empty when none is kept).
template <class M>
struct RowGeometryRead {
  const RowGeometryView<M>& view;
  const double* row;
  int stride;
  KOKKOS_INLINE_FUNCTION RowGeometryRead(const RowGeometryView<M>& v, const int g)
      : view(v),
        row(v.data() ? v.data() + static_cast<std::size_t>(g) * v.stride(0) : nullptr),
        stride(static_cast<int>(v.stride(1))) {}
  KOKKOS_FORCEINLINE_FUNCTION double operator()(const int g, const int c, const int q) const {
    if constexpr (kHostMemory<M>)
      return row[c * stride + q];
    else
      return view(g, c, q);
  }
};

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
