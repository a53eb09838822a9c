// Sums over a half neighbour list (each pair once): the kernel of particle g adds the pair's contribution to
// its own sum and scatters the partner's share to j. PairScatter holds the scattered sums between the pair
// launch and the launch that reads them.
//
// Launches by rows (devices; on hosts only when members of one row block leave threads idle, e.g.
// set_row_blocks(1) for a lone member on two threads, or when asked, Items::Rows): host backends (few
// threads) use one copy of the sums per thread (the thread's UniqueToken), so the pair launch needs no
// atomics; the reading launch adds the copies in a fixed order (copy 0, 1, ...) and sets them back to zero.
// With a static schedule the result is then the same from run to run for a given thread count and batch.
// Devices, and hosts with more than kMaxCopies threads, use a single copy updated atomically (the order of
// the additions, and so the last bits, then vary between runs).
//
// Host backends normally run the half-list launches with one row block of a member per work item
// (member_items): a member's particles only pair with each other, and a half list built with row blocks
// (MemberData::blocks, kernels/batch.hpp) holds a pair of two blocks in both rows, so the work item that
// holds a block is the only one to touch its sums. It adds into copy 0 without atomics, then finishes its
// particles in the same work item: one launch instead of two, no pass over the other copies, and no
// thread writes another's particles. The rows of a block go in index order whichever thread runs it, so a
// member's results depend only on its number of blocks: with one block they are the same bits as the same
// run alone on one thread, and with S blocks the same bits on any thread count.
#pragma once

#include <type_traits>

#include <Kokkos_Core.hpp>

#include "backend.hpp"

namespace sph {

// One work item's view of the sums: its thread's copy (Atomic = false) or the single shared copy, updated
// atomically (Atomic = true). Pair loops are instantiated for each, so the choice is made once per launch.
template <bool Atomic>
struct ScatterRow {
  double* p;
  KOKKOS_INLINE_FUNCTION void add(const int entry, const double w) const {
    if constexpr (Atomic)
      Kokkos::atomic_add(p + entry, w);
    else
      p[entry] += w;
  }
};

// The launch policy of the half-list passes with a member per work item (PairScatter::member_items): one
// work item per member of the batch, handed out one at a time (a member's results do not depend on which
// thread runs it).
template <class ExecutionSpace>
Kokkos::RangePolicy<ExecutionSpace, Kokkos::Schedule<Kokkos::Dynamic>> member_item_policy(const ExecutionSpace& exec,
                                                                                       const int n_tasks) {
  return Kokkos::RangePolicy<ExecutionSpace, Kokkos::Schedule<Kokkos::Dynamic>>(exec, 0, n_tasks, Kokkos::ChunkSize(1));
}

// A launch of `items` such work items: handed out one at a time (member_item_policy) when there are more
// items than threads, else one fixed item per thread. With no more items than threads nothing is left to
// balance, and the dynamic hand-out costs an extra barrier of the threads per launch (Kokkos 3.4 OpenMP:
// 4.6-5.0 against 3.3-3.5 us for an empty launch on 2 vCPUs, docs/performance.md).
template <class ExecutionSpace, class Functor>
void for_member_items(const char* label, const ExecutionSpace& exec, const int items, const Functor& f) {
  if (items <= exec.concurrency())
    Kokkos::parallel_for(label,
                         Kokkos::RangePolicy<ExecutionSpace, Kokkos::Schedule<Kokkos::Static>>(exec, 0, items,
                                                                                              Kokkos::ChunkSize(1)),
                         f);
  else
    Kokkos::parallel_for(label, member_item_policy(exec, items), f);
}

template <class ExecutionSpace>
struct PairScatter {
  using memory_space = typename ExecutionSpace::memory_space;
  using Token = Kokkos::Experimental::UniqueToken<ExecutionSpace, Kokkos::Experimental::UniqueTokenScope::Global>;
  static constexpr int kMaxCopies = 16;
  // Members of at most this many particles get partner mirrors (reserve_mirrors) when they have row blocks.
  // A block's work item reads its partners in other blocks from cache lines that another core has just
  // written, one random miss each (about 220 ns between two vCPUs, measured); a copy of the member's fields
  // made at the start of the item streams them instead. Measured with two blocks on 2 threads
  // (docs/performance.md): 10-15 % faster steps at N = 1000, the same at N = 8000, 1.4 % slower at
  // N = 125 000 (a copy of 5 MB per item).
  static constexpr int kMirrorParticles = 8192;

  Kokkos::View<double**, Kokkos::LayoutRight, memory_space> copies;  // n_copies x (entries); zero between uses
  // Partner mirrors (host, row blocks): per thread, room for a copy of the fields that a blocked work item
  // reads of its member's partners (reserve_mirrors; empty if none).
  Kokkos::View<double**, Kokkos::LayoutRight, memory_space> mirrors;
  Token token;
  int n_copies = 0;
  bool atomic = true;
  // How the half-list launches share out the work: Auto (member_items decides), or always by rows, or
  // always a member per work item (tests compare the two forms).
  enum class Items { Auto, Rows, Members };
  Items items = Items::Auto;

  PairScatter() = default;
  // Room for `entries` sums, all zero. A copy per thread on host backends with at most kMaxCopies threads,
  // else one copy, added to atomically; copies_allowed = false asks for the atomic form anyway (the engine's
  // device paths run on a host: src/engine/device_emulation.hpp).
  template <class Label>  // a string literal or a string object: whatever Kokkos::View takes as a label
  PairScatter(const ExecutionSpace& exec, int entries, const Label& label, const bool copies_allowed = true)
      : token(exec) {
    const bool host = kHostMemory<memory_space>;
    atomic = !host || !copies_allowed || token.size() > kMaxCopies;
    n_copies = atomic ? 1 : token.size();
    copies = Kokkos::View<double**, Kokkos::LayoutRight, memory_space>(label, n_copies, entries);
  }
  int entries() const { return static_cast<int>(copies.extent(1)); }
  // Room for `doubles` values of partner mirrors per thread (host backends with a copy per thread only).
  void reserve_mirrors(const std::size_t doubles) {
    if (atomic || mirrors.extent(1) >= doubles) return;
    mirrors = Kokkos::View<double**, Kokkos::LayoutRight, memory_space>(
        Kokkos::view_alloc(Kokkos::WithoutInitializing, "sph::pair_mirrors"), n_copies, doubles);
  }
  // The mirror of copy `id` (acquire()), if one of `doubles` values was reserved (else nullptr). Host only.
  KOKKOS_INLINE_FUNCTION double* mirror(const int id, const std::size_t doubles) const {
    if (mirrors.extent(1) < doubles || doubles == 0) return nullptr;
    return &mirrors(id, 0);
  }

  // The copy this thread adds to, for the duration of one work item (release it at the end).
  KOKKOS_INLINE_FUNCTION int acquire() const { return atomic ? 0 : token.acquire(); }
  KOKKOS_INLINE_FUNCTION void release(const int id) const {
    if (!atomic) token.release(id);
  }
  // The row of copy `id` (the value acquire() gave); with atomic, id is 0 and the row is shared.
  template <bool Atomic>
  KOKKOS_INLINE_FUNCTION ScatterRow<Atomic> row(const int id) const {
    return ScatterRow<Atomic>{&copies(id, 0)};
  }
  // Whether the half-list launches of a batch whose members have `n_tasks` row blocks in all
  // (Batch::block_items) run one block per work item: on hosts with a copy per thread, always when a member
  // has more than one block (`blocked`: its results are then the same bits on any thread count), else when
  // the members keep the threads busy: at least 80 % of the threads' time is work with whole members shared
  // out (ceil(K / T) members for each of T threads). One thread: always.
  bool member_items(const ExecutionSpace& exec, const int n_tasks, const bool blocked = false) const {
    if (atomic || n_tasks <= 0 || items == Items::Rows) return false;
    return items == Items::Members || blocked || members_keep_threads_busy(exec.concurrency(), n_tasks);
  }
  static bool members_keep_threads_busy(const int threads, const int n_tasks) {
    const int rounds = (n_tasks + threads - 1) / threads;
    return 5 * n_tasks >= 4 * rounds * threads;
  }
  // The sum of copy 0 at `entry`, set back to zero: the sum of all copies when only copy 0 holds anything
  // there (member_items), the same bits as take() (0 + s, and the other copies add +0).
  KOKKOS_INLINE_FUNCTION double take_first(const int entry) const {
    const double s = 0.0 + copies(0, entry);
    copies(0, entry) = 0.0;
    return s;
  }
  // The sum of all copies at `entry`, which are set back to zero. Only after the pair launch has finished.
  KOKKOS_INLINE_FUNCTION double take(const int entry) const {
    double s = 0.0;
    for (int c = 0; c < n_copies; ++c) {
      s += copies(c, entry);
      copies(c, entry) = 0.0;
    }
    return s;
  }
};

}  // namespace sph
