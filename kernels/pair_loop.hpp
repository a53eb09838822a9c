// The one neighbour-row iteration of the pair kernels, and the launches built on it. A pair kernel (density,
// forces, the stress sums) supplies only its pair term: what one pair computes and how that adds into the
// row's sum and, for a half list, into the partner's (kernels/density.hpp, forces.hpp, stress.hpp). The
// iteration owns the rest, once: the visit of the row's entries (in entry order, or in chunks that the host
// vectorises), the half/full list rule, the row-block test and the scatter.
//
// A pair term T (one row g, built per row by its pass) has
//   using Pair = ...;                  what one pair gives (PairValues<N> for the ChunkLoop form)
//   using Sum = ...;                   the row's sum
//   using HostLoop = ChunkLoop or LaneLoop;  how a host backend with vector units visits a row
//   static constexpr bool scatters;   whether a half list's row adds the partner's share to it (Pair's
//                                     scatter) or the partner's share is no one's (a sum over pairs)
//   static constexpr int kKept;       how many of a pair's last values the term keeps per entry (the density
//                                     pass's pair geometry; 0: none), with
//                                     void keep(q, const Pair&) const (EntryLoop) and
//                                     double* kept_row(c) const, entry 0 of kept value c of the row (ChunkLoop)
//   Pair pair(q, j) const;            the pair of entry q (partner j)
//   void add(Sum&, q, const Pair&, double share) const;      the row's part of it: share = 1 when the row
//                                     holds the pair alone, 1/2 when the partner's row holds it too
//   void scatter(const Out&, j, const Pair&) const;          the partner's part (scatters only)
//   LaneLoop only: kLaneSums, add_lane(acc, l, const Pair&, share), add_lanes(Sum&, acc).
#pragma once

#include <cstddef>
#include <type_traits>

#include <Kokkos_Core.hpp>

#include "batch.hpp"
#include "cell_list.hpp"
#include "pair_scatter.hpp"
#include "row_chunks.hpp"
#include "types.hpp"

namespace sph {

// ---- The variants, as tags ----------------------------------------------------------------------------

// The kind of a pair list (NeighborList::half): every pair in both rows (a row gathers its own share), or
// each pair in one row (which adds the partner's share too), except a pair of two row blocks
// (MemberData::blocks), which sits in both rows.
struct FullList {
  static constexpr bool half = false;
};
struct HalfList {
  static constexpr bool half = true;
};

// Whether a half list's row tests each partner for its row block: BlockTest (the member has row blocks, or
// the caller does not know), NoBlockTest (the row's block is its whole member: every partner is in it).
struct BlockTest {
  static constexpr bool test = true;
};
struct NoBlockTest {
  static constexpr bool test = false;
};

// How a row's entries are visited (kernels/row_chunks.hpp):
//   EntryLoop: one loop in entry order (GPUs, where a thread is a row; hosts without vector units);
//   ChunkLoop: per chunk of kRowChunk entries, the pairs in a loop the host vectorises (whole vectors:
//              padded_count), then the sums and the scatter in entry order: the same bits as EntryLoop;
//   LaneLoop:  lane l of kHostLanes adds entries l, l + L, ... into its own sums, which are then added
//              pairwise in a fixed order (the same terms as EntryLoop in another order: round-off). The
//              padding lanes past the row's count add with share 0.
struct EntryLoop {};
struct ChunkLoop {};
struct LaneLoop {};

// The form a pair term's rows take in memory space M.
template <class Term, class MemorySpace>
using RowLoopOf = std::conditional_t<kTwoPassRows<MemorySpace>, typename Term::HostLoop, EntryLoop>;

// What kept pair geometry a pass uses (NeighborList::geometry): none (each pair vector computed), kept by
// the density pass, or read by the force pass.
struct ComputeGeometry {};
struct KeepGeometry {};
struct ReadGeometry {};

// The values of one pair, for the ChunkLoop form's buffers.
template <int N>
struct PairValues {
  static constexpr int size = N;
  double v[N];
};

// The scatter of a pair term that scatters nothing (a sum over the cell's pairs).
struct NoScatter {
  KOKKOS_INLINE_FUNCTION void add(const int, const double) const {}
};

namespace detail {
// Pass 1 of a chunk of a term that keeps five values per entry (the density pass's pair geometry): the pairs
// of the chunk's mv entries, their first values into `buffer` and the kept ones straight into the term's
// rows. The rows are restrict parameters, so that the compiler may vectorise the loop although it stores to
// them while the pairs gather from the particles' fields.
template <class Term, int N>
KOKKOS_FORCEINLINE_FUNCTION void chunk_pairs_keeping(const Term& term, const int* const nb, const int q0,
                                                     const int mv, double (&buffer)[N][kRowChunk],
                                                     double* __restrict__ k0, double* __restrict__ k1,
                                                     double* __restrict__ k2, double* __restrict__ k3,
                                                     double* __restrict__ k4) {
  static_assert(Term::kKept == 5, "chunk_pairs_keeping: a term that keeps five values per entry");
  constexpr int S = N - 5;
  for (int u = 0; u < mv; ++u) {
    const auto p = term.pair(q0 + u, nb[u]);
    for (int c = 0; c < S; ++c) buffer[c][u] = p.v[c];
    k0[u] = p.v[S];
    k1[u] = p.v[S + 1];
    k2[u] = p.v[S + 2];
    k3[u] = p.v[S + 3];
    k4[u] = p.v[S + 4];
  }
}
}  // namespace detail

// ---- The row iteration ----------------------------------------------------------------------------------

// Row g of pair list nl through `term` into `sum`: each entry's pair, its share into the row's sum and, for
// a half list, the partner's share through `out` when the partner lies in the row's block `block` (a
// partner in another block holds the pair in its own row).
template <class List, class Blocks, class Loop, class Term, class Out, class MemorySpace>
KOKKOS_FORCEINLINE_FUNCTION void for_each_pair(const Term& term, const NeighborList<MemorySpace>& nl, const int g,
                                               const RowRange& block, const Out& out, typename Term::Sum& sum) {
  const int count = nl.count(g);
  if constexpr (std::is_same<Loop, EntryLoop>::value) {
    for (int q = 0; q < count; ++q) {
      const int j = nl.neighbor(g, q);
      const auto p = term.pair(q, j);
      const bool alone = List::half && (!Blocks::test || block.contains(j));
      if constexpr (Term::kKept > 0) term.keep(q, p);
      term.add(sum, q, p, alone ? 1.0 : 0.5);
      if constexpr (List::half && Term::scatters)
        if (alone) term.scatter(out, j, p);
    }
  } else if constexpr (std::is_same<Loop, ChunkLoop>::value) {
    using Pair = typename Term::Pair;
    constexpr int N = Pair::size, S = N - Term::kKept;  // S values for the sums, then the kept ones
    const int* const nb = row_pointer(nl.neighbors, g);
    double buffer[N][kRowChunk];
    double* kept[Term::kKept > 0 ? Term::kKept : 1] = {nullptr};
    if constexpr (Term::kKept > 0)
      for (int c = 0; c < Term::kKept; ++c) kept[c] = term.kept_row(c);
    for (int q0 = 0; q0 < count; q0 += kRowChunk) {
      const int m = count - q0 < kRowChunk ? count - q0 : kRowChunk, mv = padded_count(m);
      // Whole vectors: the lanes past m hold the row's padding (valid partners) and are not used.
      if constexpr (Term::kKept > 0)
        detail::chunk_pairs_keeping(term, nb + q0, q0, mv, buffer, kept[0] + q0, kept[1] + q0, kept[2] + q0,
                                    kept[3] + q0, kept[4] + q0);
      else
        for (int u = 0; u < mv; ++u) {
          const Pair p = term.pair(q0 + u, nb[q0 + u]);
          for (int c = 0; c < S; ++c) buffer[c][u] = p.v[c];
        }
      for (int u = 0; u < m; ++u) {
        Pair p;
        for (int c = 0; c < S; ++c) p.v[c] = buffer[c][u];
        for (int c = S; c < N; ++c) p.v[c] = 0.0;  // kept: already stored
        const int j = nb[q0 + u];
        const bool alone = List::half && (!Blocks::test || block.contains(j));
        term.add(sum, q0 + u, p, alone ? 1.0 : 0.5);
        if constexpr (List::half && Term::scatters)
          if (alone) term.scatter(out, j, p);
      }
    }
  } else {
    static_assert(std::is_same<Loop, LaneLoop>::value, "for_each_pair: EntryLoop, ChunkLoop or LaneLoop");
    constexpr int L = kHostLanes, C = Term::kLaneSums;
    const int* const nb = row_pointer(nl.neighbors, g);
    double acc[C][L];
    for (int c = 0; c < C; ++c)
      for (int l = 0; l < L; ++l) acc[c][l] = 0.0;
    const int mv = padded_count(count);
    for (int u0 = 0; u0 < mv; u0 += L)
      for (int l = 0; l < L; ++l) {
        const int q = u0 + l, j = nb[q];
        const bool alone = List::half && (!Blocks::test || block.contains(j));
        const double share = q < count ? (alone ? 1.0 : 0.5) : 0.0;
        term.add_lane(acc, l, term.pair(q, j), share);
      }
    for (int h = L / 2; h > 0; h /= 2)
      for (int c = 0; c < C; ++c)
        for (int l = 0; l < h; ++l) acc[c][l] += acc[c][l + h];
    term.add_lanes(sum, acc);
  }
}

// ---- The launches of a pair pass ----------------------------------------------------------------------
//
// A pass P (DensityPass, ForcePass) wraps a pair term with what its launches need:
//   using Reads = ...;  const Reads& reads() const;   what the rows read (the fields, or a mirror's copies)
//   std::size_t mirror_doubles(total) const;   room a partner mirror needs (PairScatter::mirrors)
//   Reads mirrored(Reads, double* mirror, first, last, total) const;   reads from a mirror of [first, last)
//   Sum row<List, Blocks>(md, box, reads, g, block, out) const;   row g (for_each_pair with its term)
//   void scatter_own(out, g, const Sum&) const;   a half list's row: its own sum into the scatter
//   void finish(md, g, const Sum&) const;          a full list's row: the particle's result from its sum
//   void finish_half(md, g, sc, first) const;      a half list: from the scatter's sums (take or take_first)
namespace detail {

// Every particle of the batch's members a work item: a full list finishes its rows in the same launch; a
// half list adds into the thread's copy of the scatter (or the shared one, atomically), read by pair_read.
template <class List, bool Atomic, class Box, class Pass, class ExecutionSpace, class MemorySpace>
void pair_rows(const char* label, const ExecutionSpace& exec, const Batch<MemorySpace>& b, const Pass& pass,
               const PairScatter<ExecutionSpace>& sc) {
  Kokkos::parallel_for(
      label, Kokkos::RangePolicy<ExecutionSpace>(exec, 0, b.work()), KOKKOS_LAMBDA(const int t) {
        const int k = b.member(t), g = b.particle(t);
        const MemberData md = b.members(k);
        if (md.phase != kPhaseInStep) return;  // the device-resident step: not stepping now
        const Box box = BoxOf<Box>::make(md);
        int id = 0;
        ScatterRow<Atomic> out{nullptr};
        // Plain ifs on List::half: nvcc does not let an extended lambda capture a variable first inside an
        // if constexpr.
        if (List::half) {
          id = sc.acquire();
          out = sc.template row<Atomic>(id);
        }
        const RowRange block = block_range_of(g, k, b.n, md.blocks);
        const auto sum = pass.template row<List, BlockTest>(md, box, pass.reads(), g, block, out);
        if (List::half) {
          pass.scatter_own(out, g, sum);
          sc.release(id);
        } else {
          pass.finish(md, g, sum);
        }
      });
}

// A half list's second launch: every particle's result from the scatter's sums.
template <class Pass, class ExecutionSpace, class MemorySpace>
void pair_read(const char* label, const ExecutionSpace& exec, const Batch<MemorySpace>& b, const Pass& pass,
               const PairScatter<ExecutionSpace>& sc) {
  Kokkos::parallel_for(
      label, Kokkos::RangePolicy<ExecutionSpace>(exec, 0, b.work()), KOKKOS_LAMBDA(const int t) {
        const int k = b.member(t), g = b.particle(t);
        const MemberData md = b.members(k);
        if (md.phase != kPhaseInStep) return;
        pass.finish_half(md, g, sc, false);
      });
}

}  // namespace detail

// Row block s of member k of a half-list pass (PairScatter::member_items, MemberData::blocks; s below the
// member's blocks): the rows of the block in order, adding into copy 0 of the scatter, then the block's
// results from the sums. A block's sums get additions only from its own rows, so it finishes them without
// waiting for the others. With row blocks, what the rows read of the member comes from a partner mirror
// copied here (PairScatter::mirrors; the same values, so the same bits). With one block per member these
// are the same operations in the same order as pair_rows and pair_read on one thread.
template <class Box, class Pass, class ExecutionSpace, class MemorySpace>
KOKKOS_INLINE_FUNCTION void pair_block(const Batch<MemorySpace>& b, const Pass& pass,
                                       const PairScatter<ExecutionSpace>& sc, const int k, const int s) {
  const MemberData md = b.members(k);
  const RowRange block = block_range(k, b.n, md.blocks, s);
  const Box box = BoxOf<Box>::make(md);
  const ScatterRow<false> out = sc.template row<false>(0);
  const int id = sc.acquire();
  if (md.blocks > 1) {
    const std::size_t total = static_cast<std::size_t>(b.members.extent(0)) * b.n;
    typename Pass::Reads mirrored = pass.reads();
    if (double* const mirror = sc.mirror(id, pass.mirror_doubles(total)))
      mirrored = pass.mirrored(pass.reads(), mirror, static_cast<std::size_t>(k) * b.n,
                               static_cast<std::size_t>(k + 1) * b.n, total);
    for (int g = block.first; g < block.last; ++g)
      pass.scatter_own(out, g, pass.template row<HalfList, BlockTest>(md, box, mirrored, g, block, out));
  } else {
    for (int g = block.first; g < block.last; ++g)
      pass.scatter_own(out, g, pass.template row<HalfList, NoBlockTest>(md, box, pass.reads(), g, block, out));
  }
  sc.release(id);
  for (int g = block.first; g < block.last; ++g) pass.finish_half(md, g, sc, true);
}

// A pass over the batch's members: one launch with a row block per work item (host, half list,
// PairScatter::member_items), or by rows: one launch (full list) or a pair launch and a reading launch
// (half list). The labels: of the full list's launch, of the half list's pair launch, of the members'.
template <class Box, class Pass, class ExecutionSpace, class MemorySpace>
void run_pair_pass(const ExecutionSpace& exec, const Batch<MemorySpace>& b, const Pass& pass,
                   const PairScatter<ExecutionSpace>& sc, const bool half, const char* label,
                   const char* pairs_label, const char* members_label) {
  if constexpr (kHostMemory<MemorySpace>) {
    if (half && sc.member_items(exec, b.block_items, b.blocked)) {
      const Batch<MemorySpace> batch = b;
      const int per_member = b.max_blocks;
      for_member_items(
          members_label, exec, b.n_tasks * per_member, KOKKOS_LAMBDA(const int item) {
            const int k = batch.tasks(item / per_member), s = item % per_member;
            if (s < batch.members(k).blocks) pair_block<Box>(batch, pass, sc, k, s);
          });
      return;
    }
  }
  if (!half) {
    detail::pair_rows<FullList, false, Box>(label, exec, b, pass, sc);
    return;
  }
  if (sc.atomic)
    detail::pair_rows<HalfList, true, Box>(pairs_label, exec, b, pass, sc);
  else
    detail::pair_rows<HalfList, false, Box>(pairs_label, exec, b, pass, sc);
  detail::pair_read(label, exec, b, pass, sc);
}

}  // namespace sph
