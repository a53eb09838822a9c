// Pair loops in two passes on host backends. A CPU core runs the pair loop of one row (particle g) at a
// time, and the loop's sums (the density, the force on g) and the half list's scatter to the partners are
// sequential: the compiler cannot turn such a loop into vector instructions. So on host backends the pair
// kernels split each row into chunks of kRowChunk entries and run two loops over a chunk:
//   1. the pair terms of every entry (pair vector, minimum image, spline, pressure and viscous terms) into
//      small local arrays; the entries are independent, reads come through restrict pointers, and the
//      compiler vectorises the loop (four entries per instruction with AVX2);
//   2. the sums and the scatter, in the entry order of the single loop.
// Each entry's terms are the same expressions as in the single loop, evaluated lane by lane, and the sums
// keep their order, so the results are the same bits as the single loop's (which GPUs run: there a thread
// is a row, and local arrays would live in slow local memory).
#pragma once

#include <type_traits>

#include <Kokkos_Core.hpp>

namespace sph {

// Whether the host compiler targets vector units with gathers and masked selects (AVX2 or wider: the
// build's SPHSHEAR_ARCH). With the x86-64 baseline (SSE2, two lanes, gathers and selects emulated) the
// vectorised density pass was 1.3x slower than the single loop, so the single loop stays there.
#if defined(__AVX2__)
inline constexpr bool kHostVectorUnits = true;
#else
inline constexpr bool kHostVectorUnits = false;
#endif

// Whether the pair loops of this memory space run in two passes per chunk.
template <class MemorySpace>
inline constexpr bool kTwoPassRows = kHostVectorUnits && std::is_same<MemorySpace, Kokkos::HostSpace>::value;

// Entries per chunk: the local arrays of a chunk (at most 4 x 32 doubles) stay in L1, and most rows of a
// pair list (15-60 entries) take one or two chunks.
inline constexpr int kRowChunk = 32;

// Row g of a rank-2 or rank-3 host View with its last index contiguous (LayoutRight), as a pointer:
// element (g, i) is p[i], and (g, c, i) is p[c * v.stride(1) + i].
template <class View>
KOKKOS_INLINE_FUNCTION typename View::pointer_type row_pointer(const View& v, const int g) {
  static_assert(std::is_same<typename View::array_layout, Kokkos::LayoutRight>::value,
                "row_pointer: the two-pass pair loops need rows with the last index contiguous (LayoutRight)");
  return v.data() + static_cast<std::size_t>(g) * v.stride(0);
}

// The data of a host View of particle vectors (LayoutRight: component a of particle j is p[3 j + a]).
template <class View>
KOKKOS_INLINE_FUNCTION typename View::pointer_type vector_pointer(const View& v) {
  static_assert(std::is_same<typename View::array_layout, Kokkos::LayoutRight>::value,
                "vector_pointer: the two-pass pair loops need particle vectors stored as (j, a), LayoutRight");
  return v.data();
}

}  // namespace sph
