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

#include "backend.hpp"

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
inline constexpr bool kTwoPassRows = kHostVectorUnits && kHostMemory<MemorySpace>;

// Entries per chunk: the local arrays of a chunk (at most 4 x 32 doubles) stay in L1, and most rows of a
// pair list (15-60 entries) take one or two chunks.
inline constexpr int kRowChunk = 32;

// Doubles per vector register of the host build: the first pass of a chunk runs over whole vectors, i.e. over
// the chunk's entries rounded up to a multiple of kHostLanes (padded_count), so that only the vector loop
// runs, not the narrower and scalar loops that the compiler adds for the last entries (the rows of a half
// list are 10-25 entries long, and those loops took about a third of the pair loops' time). The lanes past
// the row's count compute a pair that is then not used. For that, every neighbour list keeps valid
// partners in those entries (pad_row, kernels/cell_list.hpp) and has a capacity that is a multiple of
// kRowPad, so that they exist.
#if defined(__AVX512F__)
inline constexpr int kHostLanes = 8;
#elif defined(__AVX2__)
inline constexpr int kHostLanes = 4;
#else
inline constexpr int kHostLanes = 1;
#endif
inline constexpr int kRowPad = 8;
static_assert(kRowPad % kHostLanes == 0 && kRowChunk % kRowPad == 0, "row_chunks: pads must tile the chunks");
KOKKOS_INLINE_FUNCTION int padded_count(const int m) { return (m + kHostLanes - 1) / kHostLanes * kHostLanes; }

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
