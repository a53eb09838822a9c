// Density by summation with the self term, rho_i = m sum_j W_ij, the Tait pressure P_i = P(rho_i), and the
// per-particle factors of the pair loops (P_i / rho_i^2 and 1 / rho_i), for the batch's members, over their
// pair lists. The pair list is filtered from the stored (Verlet) list (kernels/cell_list.hpp) with a small
// pair skin, so that it stays valid for several steps (src/engine/ensemble.cpp decides when to filter again). Where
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
#include "pair_loop.hpp"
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

}  // namespace detail

// The pair term of the density pass (kernels/pair_loop.hpp) of row g: W_ij into the row's sum and, through a
// half list's scatter, into j's; with KeepGeometry also each entry's pair geometry (d, |d|, the image's
// velocity shift) into the list, for the force pass of the same positions.
template <class Kernel, class Box, class MemorySpace, class Geometry>
struct DensityTerm {
  static constexpr bool kKeep = std::is_same<Geometry, KeepGeometry>::value;
  using Pair = PairValues<kKeep ? 6 : 1>;  // W_ij, then (kept) d, |d|, shift
  using Sum = double;
  using HostLoop = ChunkLoop;
  static constexpr bool scatters = true;
  static constexpr int kKept = kKeep ? 5 : 0;

  const Box& box;
  double ih;
  VectorRead<MemorySpace> x;
  const RowGeometryView<MemorySpace>& geometry;
  int g;
  double xi[3];

  KOKKOS_FORCEINLINE_FUNCTION Pair pair(const int /*q*/, const int j) const {
    double d[3] = {xi[0] - x(j, 0), xi[1] - x(j, 1), xi[2] - x(j, 2)};
    double shift[3] = {0.0, 0.0, 0.0};
    box.minimum_image(d, shift);
    const double r = math::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    Pair p;
    p.v[0] = Kernel::W_inv(r, ih);
    if constexpr (kKeep) {
      p.v[1] = d[0];
      p.v[2] = d[1];
      p.v[3] = d[2];
      p.v[4] = r;
      p.v[5] = shift[2];
    }
    return p;
  }
  KOKKOS_FORCEINLINE_FUNCTION void add(Sum& sum, const int /*q*/, const Pair& p, const double /*share*/) const {
    sum += p.v[0];
  }
  KOKKOS_FORCEINLINE_FUNCTION void keep(const int q, const Pair& p) const {
    for (int c = 0; c < 5; ++c) geometry(g, c, q) = p.v[1 + c];
  }
  KOKKOS_FORCEINLINE_FUNCTION double* kept_row(const int c) const { return &geometry(g, c, 0); }
  template <class Out>
  KOKKOS_FORCEINLINE_FUNCTION void scatter(const Out& out, const int j, const Pair& p) const {
    out.add(j, p.v[0]);
  }
};

// The density pass (kernels/pair_loop.hpp, run_pair_pass): sum_j W_ij with the self term, finished in the
// same launch (full list) or from the scatter's sums (half list). W_ij of an entry beyond 2h is exactly 0
// (the kernels' support), so the entries of the pair skin add +0 and change no bit of the sums.
template <class Kernel, class Box, class MemorySpace, class Geometry>
struct DensityPass {
  using Term = DensityTerm<Kernel, Box, MemorySpace, Geometry>;
  struct Reads {
    VectorView<MemorySpace> x;
  };
  Fields<MemorySpace> fields;
  NeighborList<MemorySpace> nl;
  Reads in;
  bool predict;

  KOKKOS_INLINE_FUNCTION const Reads& reads() const { return in; }
  KOKKOS_INLINE_FUNCTION std::size_t mirror_doubles(const std::size_t total) const { return 3 * total; }
  KOKKOS_INLINE_FUNCTION Reads mirrored(const Reads& r, double* const mirror, const std::size_t first,
                                        const std::size_t last, const std::size_t total) const {
    for (std::size_t e = 3 * first; e < 3 * last; ++e) mirror[e] = r.x.data()[e];
    return Reads{VectorView<MemorySpace>(mirror, total)};
  }
  template <class List, class Blocks, class Loop = RowLoopOf<Term, MemorySpace>, class Out>
  KOKKOS_FORCEINLINE_FUNCTION double row(const MemberData& md, const Box& box, const Reads& r, const int g,
                                         const RowRange& block, const Out& out) const {
    const double ih = 1.0 / md.params.h;
    const Term term{box, ih, VectorRead<MemorySpace>(r.x), nl.geometry, g, {r.x(g, 0), r.x(g, 1), r.x(g, 2)}};
    double sum = List::half ? 0.0 : Kernel::W_inv(0.0, ih);
    for_each_pair<List, Blocks, Loop>(term, nl, g, block, out, sum);
    return sum;
  }
  template <class Out>
  KOKKOS_FORCEINLINE_FUNCTION void scatter_own(const Out& out, const int g, const double sum) const {
    out.add(g, sum);
  }
  KOKKOS_INLINE_FUNCTION void finish(const MemberData& md, const int g, const double sum) const {
    finish_density(md, fields, g, sum, predict);
  }
  template <class Scatter>
  KOKKOS_INLINE_FUNCTION void finish_half(const MemberData& md, const int g, const Scatter& sc, const bool first) const {
    const double w0 = Kernel::W(0.0, md.params.h);
    finish_density(md, fields, g, w0 + (first ? sc.take_first(g) : sc.take(g)), predict);
  }
};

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
// when pairs.keep_geometry. Launches (run_pair_pass): one (full list), or a pair launch that adds W_ij to
// both particles through `scatter` (at least K n entries) and one that reads the sums (half list), or one
// with a member per work item (half list, PairScatter::member_items).
template <class Box, class Kernel = CubicSpline, class ExecutionSpace, class MemorySpace>
void compute_density(const ExecutionSpace& exec, const Batch<MemorySpace>& batch, const Fields<MemorySpace>& f,
                     NeighborList<MemorySpace>& pairs, bool predict, const PairScatter<ExecutionSpace>& scatter) {
  const int total = static_cast<int>(f.x.extent(0));
  if (pairs.half && scatter.entries() < total)
    throw std::logic_error("compute_density: the half list's scatter has fewer entries than particles");
  if (pairs.keep_geometry && !pairs.has_geometry()) detail::reserve_rows(exec, pairs, total, pairs.capacity);
  auto run = [&](auto geometry) {
    using Pass = DensityPass<Kernel, Box, MemorySpace, decltype(geometry)>;
    const Pass pass{f, pairs, {f.x}, predict};
    run_pair_pass<Box>(exec, batch, pass, scatter, pairs.half, "sph::density", "sph::density_pairs",
                       "sph::density_members");
  };
  if (pairs.keep_geometry)
    run(KeepGeometry{});
  else
    run(ComputeGeometry{});
}

// Both: the pair list from the stored one, then the density (tests, benchmarks).
template <class Box, class Kernel = CubicSpline, class ExecutionSpace, class MemorySpace>
void filter_and_density(const ExecutionSpace& exec, const Batch<MemorySpace>& batch, const Fields<MemorySpace>& f,
                        const NeighborList<MemorySpace>& stored, NeighborList<MemorySpace>& pairs, bool predict,
                        const PairScatter<ExecutionSpace>& scatter) {
  filter_pairs<Box>(exec, batch, f.x, f.x_filter, stored, pairs);
  compute_density<Box, Kernel>(exec, batch, f, pairs, predict, scatter);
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
