// Density by summation with the self term, rho_i = m sum_j W_ij, the Tait pressure P_i = P(rho_i), and the
// per-particle factors of the pair loops (P_i / rho_i^2 and 1 / rho_i), for the batch's members, over their
// pair lists. The pair list is filtered from the stored (Verlet) list (kernels/cell_list.hpp) with a small
// pair skin, so that it stays valid for several steps (src/ensemble.cpp decides when to filter again). Where
// the pair list keeps the pair geometry, the density pass stores each entry's pair vector and the force
// launch reads it instead of recomputing it. The density launch can also form the integrator's predicted
// velocity v~ = v + a dt/2 (it needs nothing from the neighbours).
#pragma once

#include <stdexcept>
#include <type_traits>

#include <Kokkos_Core.hpp>

#include "batch.hpp"
#include "cell_list.hpp"
#include "cubic_spline.hpp"
#include "pair_scatter.hpp"
#include "row_chunks.hpp"
#include "types.hpp"

namespace sph {

// Density, pressure and the per-particle factors of particle g from its summed kernel values (self term
// included) and, with predict, the predictor.
template <class MemorySpace>
KOKKOS_INLINE_FUNCTION void finish_density(const MemberData& md, const Fields<MemorySpace>& f, const int g,
                                           const double kernel_sum, const bool predict) {
  const double r = md.params.mass * kernel_sum;
  const double P = md.params.eos.pressure(r);
  f.rho(g) = r;
  f.p(g) = P;
  f.p_over_rho2(g) = P / (r * r);
  f.inv_rho(g) = 1.0 / r;
  if (predict) {
    const double half = 0.5 * md.dt;
    for (int c = 0; c < 3; ++c) f.v_pred(g, c) = f.v(g, c) + f.a(g, c) * half;
  }
}

namespace detail {
// Row g of the filter (filter_pass): the entries of g's stored row within sqrt(cut2) of the positions x, in
// the stored order, into g's row of `neighbors` (at most `capacity` of them, padded: pad_row), with g's
// position recorded in x_filter. Returns the count, which may exceed the capacity (the row is then
// incomplete and the caller grows the list).
template <class Box, class MemorySpace>
KOKKOS_INLINE_FUNCTION int filter_row(const Box& box, const double cut2, const VectorView<MemorySpace>& x,
                                      const VectorView<MemorySpace>& x_filter, const NeighborList<MemorySpace>& in,
                                      const CountView<MemorySpace>& counts,
                                      const RowsView<MemorySpace>& neighbors, const int capacity,
                                      const int g) {
  const double xi = x(g, 0), yi = x(g, 1), zi = x(g, 2);
  x_filter(g, 0) = xi;
  x_filter(g, 1) = yi;
  x_filter(g, 2) = zi;
  int count = 0;
  const int stored_count = in.count(g);
  const int cap = capacity;  // a local copy: the int stores below could alias a captured one
  for (int q = 0; q < stored_count; ++q) {
    const int j = in.neighbor(g, q);
    double d[3] = {xi - x(j, 0), yi - x(j, 1), zi - x(j, 2)};
    box.minimum_image(d);
    const double r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    if (count < cap) neighbors(g, count) = j;  // written either way, kept only when inside
    count += r2 < cut2 ? 1 : 0;                      // (no branch on the distance)
  }
  counts(g) = count;
  if (count <= cap) pad_row(neighbors, g, count, cap);
  return count;
}

// The square of a member's pair range (MemberData::pair_range, 2h if 0): what the filter keeps.
KOKKOS_INLINE_FUNCTION double filter_range2(const MemberData& md) {
  const double cut = md.pair_range > 0.0 ? md.pair_range : md.params.cutoff();
  return cut * cut;
}

// The filter: one pass over the stored list of each particle g that keeps the entries within the member's
// pair range (MemberData::pair_range, 2h if 0), in the stored order, and records the positions it was
// filtered at (x_filter). Returns the largest count.
template <class Box, class ExecutionSpace, class MemorySpace>
int filter_pass(const ExecutionSpace& exec, const Batch<MemorySpace>& b, const VectorView<MemorySpace>& x,
                const VectorView<MemorySpace>& x_filter, const NeighborList<MemorySpace>& in,
                const NeighborList<MemorySpace>& out_list) {
  const auto counts = out_list.counts;
  const auto neighbors = out_list.neighbors;
  const int capacity = out_list.capacity;
  int max_count = 0;
  Kokkos::parallel_reduce(
      "sph::neighbor_filter", Kokkos::RangePolicy<ExecutionSpace>(exec, 0, b.work()), KOKKOS_LAMBDA(const int t, int& m) {
        const int k = b.member(t), g = b.particle(t);
        const MemberData md = b.members(k);
        const Box box = BoxOf<Box>::make(md);
        const int count = filter_row(box, filter_range2(md), x, x_filter, in, counts, neighbors, capacity, g);
        if (count > m) m = count;
      },
      Kokkos::Max<int>(max_count));
  return max_count;
}

// The first loop of the host's two passes (kernels/row_chunks.hpp) over mv entries (a multiple of
// kHostLanes, padded_count): the kernel values W_ij into w and, with Keep, the pair geometry into g0..g4,
// from the same expressions as the single loop. The pointers are parameters so that their restrict
// qualifiers hold: the compiler may then vectorise the loop although it gathers from x and stores the
// geometry.
template <bool Keep, class Box>
KOKKOS_INLINE_FUNCTION void density_chunk(const Box& box, const int mv, const int* __restrict__ nb,
                                          const double* __restrict__ xp, const double xi[3], const double ih,
                                          double* __restrict__ w, double* __restrict__ g0, double* __restrict__ g1,
                                          double* __restrict__ g2, double* __restrict__ g3, double* __restrict__ g4) {
  for (int u = 0; u < mv; ++u) {
    const int j = nb[u];
    double d[3] = {xi[0] - xp[3 * j], xi[1] - xp[3 * j + 1], xi[2] - xp[3 * j + 2]};
    double shift[3] = {0.0, 0.0, 0.0};
    box.minimum_image(d, shift);
    const double r = math::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    if constexpr (Keep) {
      g0[u] = d[0];
      g1[u] = d[1];
      g2[u] = d[2];
      g3[u] = r;
      g4[u] = shift[2];
    }
    w[u] = CubicSpline::W_inv(r, ih);
  }
}

// Row g of the density pass: `sum` plus W_ij of g's pair-list entries in entry order, with each W_ij also
// added to j through `out` (Half) when j lies in g's row block `block` (a partner in another block has g in
// its own row: MemberData::blocks) and, with Keep, the entries' pair geometry stored. TwoPass: the host's
// chunked form (kernels/row_chunks.hpp), which must give the same bits as the single loop (tests compare
// the two). Blocked = false: `block` is the whole member, so every partner is in it (no test per entry).
template <bool TwoPass, bool Half, bool Atomic, bool Keep, class Box, bool Blocked = true, class MemorySpace>
KOKKOS_FORCEINLINE_FUNCTION double density_row(const Box& box, const double ih, const VectorView<MemorySpace>& x,
                                          const NeighborList<MemorySpace>& nl, const int g, const RowRange& block,
                                          const ScatterRow<Atomic>& out, double sum) {
  const auto& geometry = nl.geometry;
  const double xi[3] = {x(g, 0), x(g, 1), x(g, 2)};
  const int count = nl.count(g);
  if constexpr (TwoPass) {
    // The kernel values (and the kept geometry) of a chunk in a vectorised loop, then the sum and the
    // scatter in entry order.
    const int* const nb = row_pointer(nl.neighbors, g);
    double* gp[5] = {nullptr, nullptr, nullptr, nullptr, nullptr};
    if constexpr (Keep)
      for (int c = 0; c < 5; ++c) gp[c] = row_pointer(geometry, g) + c * geometry.stride(1);
    double wb[kRowChunk];
    for (int q0 = 0; q0 < count; q0 += kRowChunk) {
      const int m = count - q0 < kRowChunk ? count - q0 : kRowChunk;
      double* gq[5] = {nullptr, nullptr, nullptr, nullptr, nullptr};  // entry q0 of each component
      if constexpr (Keep)
        for (int c = 0; c < 5; ++c) gq[c] = gp[c] + q0;
      density_chunk<Keep>(box, padded_count(m), nb + q0, vector_pointer(x), xi, ih, wb, gq[0], gq[1], gq[2], gq[3],
                          gq[4]);
      for (int u = 0; u < m; ++u) {
        sum += wb[u];
        if constexpr (Half) {
          const int j = nb[q0 + u];
          if (!Blocked || block.contains(j)) out.add(j, wb[u]);
        }
      }
    }
  } else {
    for (int q = 0; q < count; ++q) {
      const int j = nl.neighbor(g, q);
      double d[3] = {xi[0] - x(j, 0), xi[1] - x(j, 1), xi[2] - x(j, 2)};
      double shift[3] = {0.0, 0.0, 0.0};
      box.minimum_image(d, shift);
      const double r = math::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
      if constexpr (Keep) {
        geometry(g, 0, q) = d[0];
        geometry(g, 1, q) = d[1];
        geometry(g, 2, q) = d[2];
        geometry(g, 3, q) = r;
        geometry(g, 4, q) = shift[2];
      }
      const double w = CubicSpline::W_inv(r, ih);
      sum += w;
      if constexpr (Half)
        if (!Blocked || block.contains(j)) out.add(j, w);
    }
  }
  return sum;
}

// The density pass over the pair list: sum_j W_ij, finished in the same launch (full list) or also added
// to j through the scatter (half list). W_ij of an entry beyond 2h is exactly 0 (the spline's support), so
// the entries of the pair skin add +0 and change no bit of the sums. With Keep, each entry's pair geometry
// is stored for the force launch of the same positions.
template <bool Half, bool Atomic, bool Keep, class Box, class ExecutionSpace, class MemorySpace>
void density_pass(const ExecutionSpace& exec, const Batch<MemorySpace>& b, const Fields<MemorySpace>& f,
                  const NeighborList<MemorySpace>& nl, const PairScatter<ExecutionSpace>& sc, const bool predict) {
  const Fields<MemorySpace> fields = f;
  const auto x = f.x;
  Kokkos::parallel_for(
      Half ? "sph::density_pairs" : "sph::density", Kokkos::RangePolicy<ExecutionSpace>(exec, 0, b.work()),
      KOKKOS_LAMBDA(const int t) {
        const int k = b.member(t), g = b.particle(t);
        const MemberData md = b.members(k);
        if (md.phase != kPhaseInStep) return;  // the device-resident step: not stepping now
        const Box box = BoxOf<Box>::make(md);
        const double ih = 1.0 / md.params.h;
        int id = 0;
        ScatterRow<Atomic> out{nullptr};
        // Plain ifs on Half: nvcc does not let an extended lambda capture a variable first inside an if constexpr.
        if (Half) {
          id = sc.acquire();
          out = sc.template row<Atomic>(id);
        }
        const double start = Half ? 0.0 : CubicSpline::W_inv(0.0, ih);
        const RowRange block = block_range_of(g, k, b.n, md.blocks);
        const double sum =
            density_row<kTwoPassRows<MemorySpace>, Half, Atomic, Keep, Box>(box, ih, x, nl, g, block, out, start);
        if (Half) {
          out.add(g, sum);
          sc.release(id);
        } else {
          finish_density(md, fields, g, sum, predict);
        }
      });
}

// Row block s of member k of the half-list density pass (PairScatter::member_items, MemberData::blocks; s
// below the member's blocks): the rows of the block in order, adding into copy 0 of the scatter, then the
// block's densities from the sums. A block's sums get additions only from its own rows, so it finishes
// them without waiting for the others. With one block per member these are the same operations in the same
// order as density_pass and the reading launch on one thread.
template <bool Keep, class Box, class ExecutionSpace, class MemorySpace>
KOKKOS_INLINE_FUNCTION void density_block(const Batch<MemorySpace>& b, const Fields<MemorySpace>& fields,
                                          const NeighborList<MemorySpace>& nl, const PairScatter<ExecutionSpace>& sc,
                                          const int k, const int s, const bool predict) {
  const auto& x = fields.x;
  const MemberData md = b.members(k);
  const RowRange block = block_range(k, b.n, md.blocks, s);
  const Box box = BoxOf<Box>::make(md);
  const double ih = 1.0 / md.params.h;
  const ScatterRow<false> out = sc.template row<false>(0);
  constexpr bool two_pass = kTwoPassRows<MemorySpace>;
  const int id = sc.acquire();
  // With row blocks, the positions of the member from a mirror copied here (PairScatter::mirrors; the same
  // values, so the same bits).
  double* const mirror = md.blocks > 1 ? sc.mirror(id, 3 * static_cast<std::size_t>(x.extent(0))) : nullptr;
  VectorView<MemorySpace> xr = x;
  if (mirror) {
    for (int e = 3 * k * b.n; e < 3 * (k + 1) * b.n; ++e) mirror[e] = x.data()[e];
    xr = VectorView<MemorySpace>(mirror, x.extent(0));
  }
  if (md.blocks > 1)
    for (int g = block.first; g < block.last; ++g)
      out.add(g, density_row<two_pass, true, false, Keep, Box, true>(box, ih, xr, nl, g, block, out, 0.0));
  else
    for (int g = block.first; g < block.last; ++g)
      out.add(g, density_row<two_pass, true, false, Keep, Box, false>(box, ih, x, nl, g, block, out, 0.0));
  sc.release(id);
  const double w0 = CubicSpline::W(0.0, md.params.h);
  for (int g = block.first; g < block.last; ++g) finish_density(md, fields, g, w0 + sc.take_first(g), predict);
}

// The half-list density pass with one row block of a member per work item (density_block), in one launch.
template <bool Keep, class Box, class ExecutionSpace, class MemorySpace>
void density_members(const ExecutionSpace& exec, const Batch<MemorySpace>& b, const Fields<MemorySpace>& f,
                     const NeighborList<MemorySpace>& nl, const PairScatter<ExecutionSpace>& sc, const bool predict) {
  const Fields<MemorySpace> fields = f;
  const int per_member = b.max_blocks;
  for_member_items(
      "sph::density_members", exec, b.n_tasks * per_member,
      KOKKOS_LAMBDA(const int item) {
        const int k = b.tasks(item / per_member), s = item % per_member;
        if (s < b.members(k).blocks) density_block<Keep, Box>(b, fields, nl, sc, k, s, predict);
      });
}

// The instantiation for the list's kind and the scatter's.
template <bool Keep, class Box, class ExecutionSpace, class MemorySpace>
void density_launch(const ExecutionSpace& exec, const Batch<MemorySpace>& b, const Fields<MemorySpace>& f,
                    const NeighborList<MemorySpace>& nl, const PairScatter<ExecutionSpace>& sc, const bool predict) {
  if (!nl.half)
    density_pass<false, false, Keep, Box>(exec, b, f, nl, sc, predict);
  else if (sc.atomic)
    density_pass<true, true, Keep, Box>(exec, b, f, nl, sc, predict);
  else
    density_pass<true, false, Keep, Box>(exec, b, f, nl, sc, predict);
}
}  // namespace detail

// The pair list `pairs` of the batch's members: the entries of `stored` within each member's pair range
// (MemberData::pair_range, 2h if 0) of the current positions, with the member's current box, in the stored
// order, of the stored kind (full or half); x_filter records the positions. A row that overflows the
// capacity makes it grow and the filter run again.
template <class Box, class ExecutionSpace, class MemorySpace>
void filter_pairs(const ExecutionSpace& exec, const Batch<MemorySpace>& batch, const VectorView<MemorySpace>& x,
                  const VectorView<MemorySpace>& x_filter, const NeighborList<MemorySpace>& stored,
                  NeighborList<MemorySpace>& pairs) {
  const int total = static_cast<int>(x.extent(0));
  pairs.half = stored.half;
  detail::reserve_rows(exec, pairs, total, pairs.capacity > 0 ? pairs.capacity : (stored.half ? 24 : 48));
  for (;;) {
    const int max_count = detail::filter_pass<Box>(exec, batch, x, x_filter, stored, pairs);
    pairs.max_neighbors = max_count;
    if (max_count <= pairs.capacity) return;
    detail::reserve_rows(exec, pairs, total, max_count + max_count / 4 + 8);  // rare: grow with room, run again
  }
}

// The pair lists of the device-resident step (Ensemble::advance): filter_pass for the members in step whose record
// says refilter (MemberData::refilter, set by kick_drift_resident), a no-op for the others, without a look at
// the largest row: the pair list's capacity is at least the stored list's, which holds every entry it keeps.
template <class Box, class ExecutionSpace, class MemorySpace>
void filter_resident(const ExecutionSpace& exec, const Batch<MemorySpace>& b, const VectorView<MemorySpace>& x,
                     const VectorView<MemorySpace>& x_filter, const NeighborList<MemorySpace>& in,
                     const NeighborList<MemorySpace>& out_list) {
  const auto counts = out_list.counts;
  const auto neighbors = out_list.neighbors;
  const int capacity = out_list.capacity;
  Kokkos::parallel_for(
      "sph::neighbor_filter", Kokkos::RangePolicy<ExecutionSpace>(exec, 0, b.work()), KOKKOS_LAMBDA(const int t) {
        const int k = b.member(t), g = b.particle(t);
        const MemberData md = b.members(k);
        if (md.phase != kPhaseInStep || !md.refilter) return;
        const Box box = BoxOf<Box>::make(md);
        detail::filter_row(box, detail::filter_range2(md), x, x_filter, in, counts, neighbors, capacity, g);
      });
}

// Density, pressure, P/rho^2, 1/rho and, with predict, the predictor of the batch's members from their pair
// list (which must hold every pair within 2h; pairs beyond 2h add nothing), with the pair geometry stored
// when pairs.keep_geometry. Launches: one (full list), or a pair launch that adds W_ij to both particles
// through `scatter` (at least K n entries) and one that reads the sums (half list), or one with a member
// per work item (half list, PairScatter::member_items).
template <class Box, class ExecutionSpace, class MemorySpace>
void compute_density(const ExecutionSpace& exec, const Batch<MemorySpace>& batch, const Fields<MemorySpace>& f,
                     NeighborList<MemorySpace>& pairs, bool predict, const PairScatter<ExecutionSpace>& scatter) {
  const Batch<MemorySpace> b = batch;
  const int total = static_cast<int>(f.x.extent(0));
  if (pairs.half && scatter.entries() < total)
    throw std::logic_error("compute_density: the half list's scatter has fewer entries than particles");
  if (pairs.keep_geometry && !pairs.has_geometry()) detail::reserve_rows(exec, pairs, total, pairs.capacity);
  if constexpr (std::is_same<MemorySpace, Kokkos::HostSpace>::value) {
    if (pairs.half && scatter.member_items(exec, b.block_items, b.blocked)) {
      if (pairs.keep_geometry)
        detail::density_members<true, Box>(exec, b, f, pairs, scatter, predict);
      else
        detail::density_members<false, Box>(exec, b, f, pairs, scatter, predict);
      return;
    }
  }
  if (pairs.keep_geometry)
    detail::density_launch<true, Box>(exec, b, f, pairs, scatter, predict);
  else
    detail::density_launch<false, Box>(exec, b, f, pairs, scatter, predict);
  if (!pairs.half) return;
  const Fields<MemorySpace> fields = f;
  const PairScatter<ExecutionSpace> sc = scatter;
  Kokkos::parallel_for(
      "sph::density", Kokkos::RangePolicy<ExecutionSpace>(exec, 0, b.work()), KOKKOS_LAMBDA(const int t) {
        const int k = b.member(t), g = b.particle(t);
        const MemberData md = b.members(k);
        if (md.phase != kPhaseInStep) return;
        finish_density(md, fields, g, CubicSpline::W(0.0, md.params.h) + sc.take(g), predict);
      });
}

// Both: the pair list from the stored one, then the density (tests, benchmarks).
template <class Box, class ExecutionSpace, class MemorySpace>
void filter_and_density(const ExecutionSpace& exec, const Batch<MemorySpace>& batch, const Fields<MemorySpace>& f,
                        const NeighborList<MemorySpace>& stored, NeighborList<MemorySpace>& pairs, bool predict,
                        const PairScatter<ExecutionSpace>& scatter) {
  filter_pairs<Box>(exec, batch, f.x, f.x_filter, stored, pairs);
  compute_density<Box>(exec, batch, f, pairs, predict, scatter);
}

// One cell, no batch (tests, benchmarks): density and pressure from `list` (full or half, entries within 2h),
// through the same passes (filtering such a list leaves it as it is).
template <class ExecutionSpace, class MemorySpace, class Box>
void compute_density(const ExecutionSpace& exec, const Box& box, const SPHParams& params, const Fields<MemorySpace>& f,
                     const NeighborList<MemorySpace>& list) {
  MemberData m = member_geometry(box, params.cutoff());
  m.params = params;
  const int total = static_cast<int>(f.x.extent(0));
  const PairScatter<ExecutionSpace> scatter =
      list.half ? PairScatter<ExecutionSpace>(exec, total, "sph::density_scatter") : PairScatter<ExecutionSpace>();
  NeighborList<MemorySpace> exact;
  filter_and_density<Box>(exec, single_member_batch<MemorySpace>(m, total), f, list, exact, false, scatter);
}

}  // namespace sph
