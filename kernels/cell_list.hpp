// Cell list of a cubic periodic box with Lees–Edwards awareness, the stored (Verlet) neighbour list gathered
// from it, and the rebuild test. The pair list that the pair loops use is filtered from the stored one
// (kernels/density.hpp). Every kernel works on a batch of members (kernels/batch.hpp); each member has its
// own cells, lists and box.
//
// Cells have width w = L / nc >= range / 2, nc = floor(2 L / range), the same for every member of a batch
// (cell_grid). A particle in cell (cx, cy, cz) searches the 5 x 5 x 5 block around it, except that a
// neighbour cell across an x face holds images shifted in z by the Lees–Edwards offset: there the z window is
// shifted by -(+-)delta and widened to 6 cells (delta is not a whole number of cells). The stencil hands each
// candidate over with the shift of the image it sees, so the candidate test needs no minimum-image search.
// With nc < 5 every particle is a candidate of every other (one cell, brute force).
// Inside a cell particles are sorted by index, so neighbour lists and every sum over them come out in the
// same order on every backend and thread count.
//
// Stored list and pair list (docs/physics.md §4): the stored list holds the pairs within range = 2h + skin
// when it is built; the pair list holds its entries within 2h + pair skin of the positions when it is
// filtered (filter_pairs, kernels/density.hpp). Each is renewed before it could miss a pair that the next
// one needs (needs_rebuild: the stored list every pair within 2h + pair skin, the pair list every pair
// within 2h); with skin = 0 both are renewed every step.
#pragma once

#include <type_traits>

#include <Kokkos_Core.hpp>

#include "batch.hpp"
#include "math.hpp"
#include "pair_scatter.hpp"
#include "row_chunks.hpp"
#include "types.hpp"

namespace sph {

template <class MemorySpace>
struct CellList {
  int nc = 1;      // cells per side
  int ncells = 1;  // nc^3 cells per member
  int reach = 0;   // stencil half-width in cells (cell width >= range / reach); 0: one cell, brute force
  IndexView<MemorySpace> cell_of;     // cell of each particle, within its member (0 .. ncells-1)
  CountView<MemorySpace> cell_start;  // K ncells + 1 offsets into particles (cell c of member k: k ncells + c)
  IndexView<MemorySpace> particles;   // particle indices (global) sorted by (member, cell, index)
  CountView<MemorySpace> fill;        // scratch
};

// The cell grid of a box of edge L for a list range `range`: nc cells per side of width w = L / nc >=
// range / reach, searched over a stencil of 2 reach + 1 cells per axis. Cells of half the range (reach 2)
// hand the distance test (5/2)^3 = 15.6 range^3 of candidates per particle, against 27 range^3 with cells
// of the whole range (reach 1), for 25 contiguous runs of particles instead of 9; so reach 2 is used
// whenever the stencil fits (nc >= 5, i.e. L >= 2.5 range). Smaller boxes are one cell (brute force).
struct CellGrid {
  int nc = 1;
  int reach = 0;
};
inline CellGrid cell_grid(double L, double range) {
  const int nc = static_cast<int>(2.0 * L / range);
  if (nc >= 5) return CellGrid{nc, 2};
  return CellGrid{1, 0};
}

namespace detail {
KOKKOS_INLINE_FUNCTION int cell_coordinate(double x, double half_L, double inv_w, int nc) {
  // Truncation is floor for the non-negative values of a position in the box; the clamp catches the rest.
  int c = static_cast<int>((x + half_L) * inv_w);
  return c < 0 ? 0 : (c >= nc ? nc - 1 : c);
}
// The cell (within its member, 0 .. nc^3 - 1) of particle g, in a member's box of side L.
template <class View>
KOKKOS_INLINE_FUNCTION int particle_cell(const View& x, const int g, const double L, const int nc) {
  const double half_L = 0.5 * L, inv_w = nc / L;
  const int cx = cell_coordinate(x(g, 0), half_L, inv_w, nc);
  const int cy = cell_coordinate(x(g, 1), half_L, inv_w, nc);
  const int cz = cell_coordinate(x(g, 2), half_L, inv_w, nc);
  return (cx * nc + cy) * nc + cz;
}
}  // namespace detail

namespace detail {
// start(c) = the counts fill(0 .. c-1) summed, for c = 0 .. all_cells (one scan launch).
template <class ExecutionSpace, class FillView, class StartView>
void cell_offsets(const ExecutionSpace& exec, const FillView& fill, const StartView& start, const int all_cells) {
  Kokkos::parallel_scan(
      "sph::bin_offsets", Kokkos::RangePolicy<ExecutionSpace>(exec, 0, all_cells + 1),
      KOKKOS_LAMBDA(const int c, int& running, const bool final) {
        const int count = c < all_cells ? fill(c) : 0;
        if (final) start(c) = running;
        running += count;
      });
}
// Entries [first, last) of a cell list's particles sorted by particle index (insertion sort: a cell holds a few).
template <class ParticlesView>
KOKKOS_INLINE_FUNCTION void sort_cell(const ParticlesView& particles, const int first, const int last) {
  for (int p = first + 1; p < last; ++p) {
    const int v = particles(p);
    int m = p - 1;
    while (m >= first && particles(m) > v) {
      particles(m + 1) = particles(m);
      --m;
    }
    particles(m + 1) = v;
  }
}
}  // namespace detail

// Bins the particles of the batch's members (grid.nc cells per side); members outside the batch get empty
// cells.
template <class ExecutionSpace, class MemorySpace>
void build_cell_list(const ExecutionSpace& exec, const Batch<MemorySpace>& batch, int n_members, const CellGrid grid,
                     const VectorView<MemorySpace>& x, CellList<MemorySpace>& cells) {
  const int nc = grid.nc;
  static_assert(Kokkos::SpaceAccessibility<ExecutionSpace, MemorySpace>::accessible,
                "build_cell_list: the execution space cannot access the particle memory");
  const int total = static_cast<int>(x.extent(0));
  const int ncells = nc * nc * nc;
  const int all_cells = n_members * ncells;
  if (static_cast<int>(cells.cell_start.extent(0)) != all_cells + 1) {
    cells.cell_start = CountView<MemorySpace>("sph::cell_start", all_cells + 1);
    cells.fill = CountView<MemorySpace>("sph::cell_fill", all_cells);
  }
  if (static_cast<int>(cells.cell_of.extent(0)) != total) {
    cells.cell_of = IndexView<MemorySpace>("sph::cell_of", total);
    cells.particles = IndexView<MemorySpace>("sph::cell_particles", total);
  }
  cells.nc = nc;
  cells.ncells = ncells;
  cells.reach = grid.reach;

  // Local copies for lambda capture.
  const Batch<MemorySpace> b = batch;
  auto cell_of = cells.cell_of;
  auto start = cells.cell_start;
  auto fill = cells.fill;
  auto particles = cells.particles;

  Kokkos::deep_copy(exec, fill, 0);
  Kokkos::parallel_for(
      "sph::bin_count", Kokkos::RangePolicy<ExecutionSpace>(exec, 0, b.work()), KOKKOS_LAMBDA(const int t) {
        const int k = b.member(t), g = b.particle(t);
        const int c = detail::particle_cell(x, g, b.members(k).L, nc);
        cell_of(g) = c;
        Kokkos::atomic_add(&fill(k * ncells + c), 1);
      });
  detail::cell_offsets(exec, fill, start, all_cells);
  Kokkos::deep_copy(exec, fill, 0);
  Kokkos::parallel_for(
      "sph::bin_fill", Kokkos::RangePolicy<ExecutionSpace>(exec, 0, b.work()), KOKKOS_LAMBDA(const int t) {
        const int k = b.member(t), g = b.particle(t);
        const int c = k * ncells + cell_of(g);
        particles(start(c) + Kokkos::atomic_fetch_add(&fill(c), 1)) = g;
      });
  // The atomic fill leaves each cell in scheduling order: sort each (short) cell by particle index.
  Kokkos::parallel_for(
      "sph::bin_sort", Kokkos::RangePolicy<ExecutionSpace>(exec, 0, all_cells), KOKKOS_LAMBDA(const int c) {
        detail::sort_cell(particles, start(c), start(c + 1));
      });
}

// Calls visit(j, sx, sy, sz) for every candidate neighbour j != g (global indices) of particle g of member k,
// with the shift s of the image of j that the cell stencil looks at (the image sits at x_j + s): every j within
// the list range of g comes with the shift of its nearest image, exactly once, in a fixed order. `seam_shift`
// is the Lees–Edwards offset delta (0 for plain periodic boxes). Needs reach >= 1 and nc >= 2 reach + 1.
// The stencil spans 2R + 1 cells per axis (R = reach); across an x face the z window is shifted by the
// offset and spans 2R + 2 cells. Cells of a z window are consecutive in `particles`, so each (x, y) column
// of the stencil is one run of particles per image in z (two where the window wraps). With nc = 2R + 1 the
// shifted window's first and last cell are the same cell seen through two images a box length apart, and
// at most one of them can be within range (2 range < L).
//
// HalfShell: only the stencil's forward half, so that each pair of the member is handed over once, to one of
// its two particles: the columns of x offset ox > 0; in the column ox = 0 those of y offset oy > 0; in the
// column (0, 0) the cells of z offset oz > 0 and, in g's own cell, the j > g. The cell offsets of a pair
// are antisymmetric: g sees j at (ox, oy, oz) exactly when j sees g at (-ox, -oy, -oz). In x this holds
// through the seams because x cells are exact (the Lees–Edwards shift moves only z); the z window is shifted
// only for ox != 0, where the sign of ox alone decides; and the offsets -R .. R of a periodic axis are
// distinct cells since nc >= 2R + 1. So the half shell holds each pair within range exactly once, and every
// row about half of its neighbours, wherever the particle sits in the index order.
template <bool HalfShell = false, class MemorySpace, class Visitor>
KOKKOS_INLINE_FUNCTION void for_each_candidate(const CellList<MemorySpace>& cells, const int k, const int g,
                                               const double L, const double seam_shift, Visitor&& visit) {
  const int nc = cells.nc, R = cells.reach;
  const int base = k * cells.ncells;
  const int c = cells.cell_of(g);
  const int cx = c / (nc * nc), cy = (c / nc) % nc, cz = c % nc;
  const double shift_cells = seam_shift * nc / L;
  for (int ox = HalfShell ? 0 : -R; ox <= R; ++ox) {
    int X = cx + ox, cross = 0;
    if (X < 0) { X += nc; cross = -1; }
    if (X >= nc) { X -= nc; cross = 1; }
    const double sx = cross * L;
    // An image across +x sits at z + delta: g needs j with z_j in (z_g - range - delta, z_g + range - delta).
    int zfirst = cz - R, zcount = 2 * R + 1;
    if (cross != 0) {
      zfirst = static_cast<int>(math::floor(cz - cross * shift_cells)) - R;
      zcount = 2 * R + 2;
    }
    // The window's first cell as cell zfirst0 of z image wraps0 (zfirst = zfirst0 + wraps0 nc); no integer
    // division, |wraps0| <= 2.
    int zfirst0 = zfirst, wraps0 = 0;
    while (zfirst0 < 0) { zfirst0 += nc; --wraps0; }
    while (zfirst0 >= nc) { zfirst0 -= nc; ++wraps0; }
    for (int oy = (HalfShell && ox == 0) ? 0 : -R; oy <= R; ++oy) {
      int Y = cy + oy;
      double sy = 0.0;
      if (Y < 0) { Y += nc; sy = -L; }
      if (Y >= nc) { Y -= nc; sy = L; }
      const int column = base + (X * nc + Y) * nc;
      // The half shell's column (0, 0): g's own cell and the R cells above it (no shift: cross = 0).
      const bool own_column = HalfShell && ox == 0 && oy == 0;
      int Z0 = zfirst0, wraps_first = wraps0, cells_left = zcount;
      if (own_column) {
        Z0 = cz;
        wraps_first = 0;
        cells_left = R + 1;
      }
      // The window's cells in runs of one z image each: cells Z .. Z + run - 1 of image `wraps`.
      for (int Z = Z0, wraps = wraps_first, left = cells_left; left > 0; Z = 0, ++wraps) {
        const int run = left < nc - Z ? left : nc - Z;
        const double sz = cross * seam_shift + wraps * L;
        const int end = cells.cell_start(column + Z + run);
        int p = cells.cell_start(column + Z);
        if (own_column && Z == cz && wraps == 0) {  // g's own cell comes first: only its j > g (sorted by index)
          const int own_end = cells.cell_start(column + cz + 1);
          while (p < own_end && cells.particles(p) <= g) ++p;
        }
        for (; p < end; ++p) {
          const int j = cells.particles(p);
          if (j != g) visit(j, sx, sy, sz);
        }
        left -= run;
      }
    }
  }
}

// Neighbour list of every particle of every member: the neighbours of g are neighbor(g, 0 .. count(g)-1)
// (global indices). Stored as a (K n) x capacity array (row g contiguous on host; with the GPU's LayoutLeft,
// entry q of consecutive particles is contiguous, so a warp's loads coalesce), filled in one pass; a row that
// overflows makes the build grow the capacity (keeping the rows of members outside the launch) and fill again.
template <class MemorySpace>
struct NeighborList {
  CountView<MemorySpace> counts;               // K n
  RowsView<MemorySpace> neighbors;  // K n x capacity
  int capacity = 0;
  int max_neighbors = 0;  // largest count of the last build
  // Half list: each pair once, in the row of the particle that sees the other in the forward half of its
  // cell stencil (for_each_candidate<true>), or by half_list_owns in a box too small for cells; the pair
  // kernels add it to both particles (kernels/pair_scatter.hpp). Full list: every j of g. Set before the
  // build; a list filtered from a stored one takes the stored kind.
  bool half = false;
  // A pair list can keep the pair geometry of each entry from the density pass (set keep_geometry):
  // geometry(g, 0..2, q) = d = r_g - r_j of the nearest image, (g, 3, q) = |d|, (g, 4, q) = the velocity
  // shift of that image, -n jump (0 for plain periodic boxes), so that v_g - v_j + shift is v_ij
  // (kernels/pair_geometry.hpp). The force launch of the same positions then reads them instead of
  // recomputing. Whether it pays depends on where the 40 bytes per pair live: the engine
  // keeps it on host backends while it fits in about a cache (src/engine/ensemble.hpp, PairGeometry).
  // The entry index is the last: on host (LayoutRight) each component of a row is contiguous, which the
  // vectorised pair loops need (kernels/row_chunks.hpp); on GPUs (LayoutLeft) the row index is the
  // fastest, so that a warp's loads coalesce, as for `neighbors`.
  bool keep_geometry = false;
  RowGeometryView<MemorySpace> geometry;  // K n x 5 x capacity when kept, else empty
  CountView<MemorySpace> forward;  // scratch of the build with row blocks (append_block_mirrors)

  KOKKOS_INLINE_FUNCTION int count(const int g) const { return counts(g); }
  KOKKOS_INLINE_FUNCTION int neighbor(const int g, const int q) const { return neighbors(g, q); }
  bool has_geometry() const { return keep_geometry && geometry.extent(0) == counts.extent(0) && geometry.extent(2) == neighbors.extent(1); }
};

// Which row of a half list holds the pair (g, j) of a member of n particles (global indices of the same
// member) in a box too small for the cell stencil (with cells, the stencil's half shell decides): g's when
// j follows g by less than n/2 in the member's circular index order (by exactly n/2: the smaller index).
// Every row then holds about half of its neighbours wherever the particle sits in the index order. (The
// rule j > g would give the rows of small indices most pairs: the lattice's periodic neighbours of the last
// planes have small indices, and once shear has mixed the particles, row g holds a fraction 1 - g/n of its
// neighbours, so a static split between threads gives the first thread 3/4 of the work.)
KOKKOS_INLINE_FUNCTION bool half_list_owns(const int g, const int j, const int n) {
  int d = j - g;
  if (d < 0) d += n;
  return 2 * d < n || (2 * d == n && g < j);
}

// The entries of row g past its count up to the next multiple of kRowPad (within the capacity), set to the
// row's last partner: the first pass of the host's chunked pair loops reads whole vectors of a row
// (kernels/row_chunks.hpp, padded_count), and these lanes must hold a valid partner.
template <class MemorySpace>
KOKKOS_INLINE_FUNCTION void pad_row(const RowsView<MemorySpace>& neighbors, const int g, const int count,
                                    const int capacity) {
  if (count <= 0) return;
  const int last = neighbors(g, count - 1);
  for (int q = count; q < capacity && q % kRowPad != 0; ++q) neighbors(g, q) = last;
}

namespace detail {
// Makes room for `total` rows of `capacity` entries (rounded up to a multiple of kRowPad), keeping the entries
// already there.
template <class ExecutionSpace, class MemorySpace>
void reserve_rows(const ExecutionSpace& exec, NeighborList<MemorySpace>& list, int total, int capacity) {
  capacity = (capacity + kRowPad - 1) / kRowPad * kRowPad;
  if (static_cast<int>(list.counts.extent(0)) != total) {
    list.counts = CountView<MemorySpace>("sph::neighbor_counts", total);
    list.neighbors = RowsView<MemorySpace>();
  }
  if (static_cast<int>(list.neighbors.extent(0)) == total && static_cast<int>(list.neighbors.extent(1)) == capacity &&
      (!list.keep_geometry || list.has_geometry()))
    return;
  RowsView<MemorySpace> grown(Kokkos::view_alloc(Kokkos::WithoutInitializing, "sph::neighbors"), total, capacity);
  const auto old = list.neighbors;
  if (old.extent(0) == static_cast<std::size_t>(total)) {
    const int keep = static_cast<int>(old.extent(1)) < capacity ? static_cast<int>(old.extent(1)) : capacity;
    Kokkos::parallel_for(
        "sph::neighbors_regrow", Kokkos::RangePolicy<ExecutionSpace>(exec, 0, total), KOKKOS_LAMBDA(const int g) {
          for (int q = 0; q < keep; ++q) grown(g, q) = old(g, q);
        });
  }
  list.neighbors = grown;
  list.capacity = capacity;
  if (list.keep_geometry) {
    RowGeometryView<MemorySpace> geometry(Kokkos::view_alloc(Kokkos::WithoutInitializing, "sph::pair_geometry"),
                                          total, 5, capacity);
    const auto old_geometry = list.geometry;
    if (old_geometry.extent(0) == static_cast<std::size_t>(total)) {
      const int keep = static_cast<int>(old_geometry.extent(2)) < capacity ? static_cast<int>(old_geometry.extent(2)) : capacity;
      Kokkos::parallel_for(
          "sph::pair_geometry_regrow", Kokkos::RangePolicy<ExecutionSpace>(exec, 0, total), KOKKOS_LAMBDA(const int g) {
            for (int c = 0; c < 5; ++c)
              for (int q = 0; q < keep; ++q) geometry(g, c, q) = old_geometry(g, c, q);
          });
    }
    list.geometry = geometry;
  }
}
}  // namespace detail

namespace detail {
// The rows of a half list with row blocks (MemberData::blocks) after the forward half: each pair (g, j) of
// two blocks that row g holds is also appended to row j, so that the work item of j's block computes it
// from j's side (kernels/pair_scatter.hpp). One work item per (member, block) appends to its own rows only:
// it reads the entries that the first launch gave the other blocks' rows (their counts kept in
// list.forward), in row order, so the appended entries come in the order of g. Returns the largest count;
// the rows are padded (pad_row) when they fit.
template <class ExecutionSpace, class MemorySpace>
int append_block_mirrors(const ExecutionSpace& exec, const Batch<MemorySpace>& b, NeighborList<MemorySpace>& list) {
  const int total = static_cast<int>(list.counts.extent(0));
  if (static_cast<int>(list.forward.extent(0)) != total)
    list.forward = CountView<MemorySpace>(Kokkos::view_alloc(Kokkos::WithoutInitializing, "sph::forward_counts"), total);
  const auto counts = list.counts, forward = list.forward;
  const auto neighbors = list.neighbors;
  const int capacity = list.capacity, n = b.n, per_member = b.max_blocks;
  Kokkos::deep_copy(exec, forward, counts);
  int max_count = 0;
  Kokkos::parallel_reduce(
      "sph::neighbor_list_mirrors", member_item_policy(exec, b.n_tasks * per_member),
      KOKKOS_LAMBDA(const int item, int& m) {
        const int k = b.tasks(item / per_member), s = item % per_member;
        const MemberData md = b.members(k);
        if (s >= md.blocks) return;
        const RowRange block = block_range(k, n, md.blocks, s);
        const int cap = capacity;
        for (int g = k * n; g < (k + 1) * n; ++g) {
          if (g == block.first) g = block.last;  // the other blocks' rows only
          if (g >= (k + 1) * n) break;
          const int held = forward(g) < cap ? forward(g) : cap;  // (an overflowing build runs again)
          for (int q = 0; q < held; ++q) {
            const int j = neighbors(g, q);
            if (!block.contains(j)) continue;
            const int c = counts(j);
            if (c < cap) neighbors(j, c) = g;
            counts(j) = c + 1;
          }
        }
        for (int j = block.first; j < block.last; ++j) {
          const int c = counts(j);
          if (c <= cap) pad_row(neighbors, j, c, cap);
          if (c > m) m = c;
        }
      },
      Kokkos::Max<int>(max_count));
  return max_count;
}
}  // namespace detail

namespace detail {
// Row g (particle g of member k) of the stored list: every j within md.list_cutoff through the cell list, in
// the stencil's order, into neighbors(g, .) (at most cap entries: the count beyond says how many more it
// needs), its count, the padding, and g's position at the build in x_ref. Returns the count.
template <class Box, class MemorySpace, class CountsView, class NeighborsView>
KOKKOS_INLINE_FUNCTION int neighbor_row(const CellList<MemorySpace>& cl, const MemberData& md, const int k, const int g,
                                        const int n, const bool half, const int capacity,
                                        const VectorView<MemorySpace>& x, const VectorView<MemorySpace>& x_ref,
                                        const CountsView& counts, const NeighborsView& neighbors) {
  const double cut2 = md.list_cutoff * md.list_cutoff;
  const double xi = x(g, 0), yi = x(g, 1), zi = x(g, 2);
  for (int a = 0; a < 3; ++a) x_ref(g, a) = x(g, a);
  // Local copies of the integers: the list's int stores below could alias them for all the compiler knows,
  // which would reload them at every candidate.
  const int cap = capacity, nm = n;
  const bool half_list = half;
  int count = 0;
  // Branch-free accept: j is written to the next free slot either way and the slot is kept only when j is
  // within range (the test is unpredictable: about 1 candidate in 5 passes) and `own`.
  auto accept = [&](const int j, const double r2, const bool own) {
    if (count < cap) neighbors(g, count) = j;
    count += static_cast<int>(r2 < cut2) & static_cast<int>(own);  // & not &&: no branch
  };
  if (cl.reach > 0) {
    auto test = [&](const int j, double sx, double sy, double sz) {
      const double dx = xi - x(j, 0) - sx, dy = yi - x(j, 1) - sy, dz = zi - x(j, 2) - sz;
      accept(j, dx * dx + dy * dy + dz * dz, true);
    };
    // A half list takes the stencil's forward half (each pair once, about half of them per row).
    if (half_list)
      for_each_candidate<true>(cl, k, g, md.L, md.offset, test);
    else
      for_each_candidate<false>(cl, k, g, md.L, md.offset, test);
  } else {  // box too small for the stencil: every particle of the member is a candidate
    const Box box = BoxOf<Box>::make(md);
    for (int j = k * nm; j < (k + 1) * nm; ++j) {
      if (j == g) continue;
      double d[3] = {xi - x(j, 0), yi - x(j, 1), zi - x(j, 2)};
      box.minimum_image(d);
      accept(j, d[0] * d[0] + d[1] * d[1] + d[2] * d[2], !half_list || half_list_owns(g, j, nm));
    }
  }
  counts(g) = count;
  if (count <= cap) pad_row(neighbors, g, count, cap);
  return count;
}
}  // namespace detail

// The stored list of the batch's members: all j within members(k).list_cutoff of g when built, through the
// cell list. Also records the positions it was built from (x_ref) for the rebuild test. A half list of a
// member with row blocks (MemberData::blocks > 1, host backends) then gets the mirror of each pair of two
// blocks: a second launch with one work item per block appends to the rows of its block, in the order of
// the rows that hold such a pair (append_block_mirrors).
template <class Box, class ExecutionSpace, class MemorySpace>
void build_neighbor_list(const ExecutionSpace& exec, const Batch<MemorySpace>& batch, const VectorView<MemorySpace>& x,
                         const CellList<MemorySpace>& cells, NeighborList<MemorySpace>& list,
                         const VectorView<MemorySpace>& x_ref) {
  static_assert(Kokkos::SpaceAccessibility<ExecutionSpace, MemorySpace>::accessible,
                "build_neighbor_list: the execution space cannot access the particle memory");
  const int total = static_cast<int>(x.extent(0));
  detail::reserve_rows(exec, list, total, list.capacity > 0 ? list.capacity : 64);
  const Batch<MemorySpace> b = batch;
  const CellList<MemorySpace> cl = cells;
  const int n = b.n;
  const bool half = list.half;
  for (;;) {
    const auto counts = list.counts;
    const auto neighbors = list.neighbors;
    const int capacity = list.capacity;
    int max_count = 0;
    Kokkos::parallel_reduce(
        "sph::neighbor_list", Kokkos::RangePolicy<ExecutionSpace>(exec, 0, b.work()),
        KOKKOS_LAMBDA(const int t, int& m) {
          const int k = b.member(t), g = b.particle(t);
          const int count = detail::neighbor_row<Box>(cl, b.members(k), k, g, n, half, capacity, x, x_ref, counts,
                                                      neighbors);
          if (count > m) m = count;
        },
        Kokkos::Max<int>(max_count));
    if (half && b.blocked) {
      const int mirrored = detail::append_block_mirrors(exec, b, list);
      if (mirrored > max_count) max_count = mirrored;
    }
    list.max_neighbors = max_count;
    if (max_count <= list.capacity) return;
    detail::reserve_rows(exec, list, total, max_count + max_count / 4 + 8);  // rare: grow with room, fill again
  }
}

// The stored lists of the device-resident step (Ensemble::advance): the build of the members whose record says
// rebuild (MemberData::rebuild, set by kick_drift_resident, which also cleared their cell counts), launched
// every step whether or not a member needs it, so that the host need not know: bin_count, bin_offsets (over
// all members' cells: the others add their counts, which only moves their ranges), bin_fill (counting each
// cell back down to 0), bin_sort and neighbor_list, each a no-op for the other members. The same cells, rows
// and x_ref as build_cell_list and build_neighbor_list for those members, without a look at the largest row:
// a row longer than the list's capacity marks its member kPhaseOverflow in `table` (the launches after skip
// it; the host grows the list and completes the step). Needs the cell list and the stored list allocated (a
// host build first).
template <class Box, class ExecutionSpace, class MemorySpace>
void rebuild_resident(const ExecutionSpace& exec, const Batch<MemorySpace>& batch,
                      const Kokkos::View<MemberData*, MemorySpace>& table, const VectorView<MemorySpace>& x,
                      const CellList<MemorySpace>& cells, const NeighborList<MemorySpace>& list,
                      const VectorView<MemorySpace>& x_ref, const int overflow_limit = 0) {
  const Batch<MemorySpace> b = batch;
  const Kokkos::View<MemberData*, MemorySpace> members = table;
  const CellList<MemorySpace> cl = cells;
  const int nc = cells.nc, ncells = cells.ncells, all_cells = static_cast<int>(cells.cell_start.extent(0)) - 1;
  const auto cell_of = cells.cell_of;
  const auto start = cells.cell_start;
  const auto fill = cells.fill;
  const auto particles = cells.particles;
  Kokkos::parallel_for(
      "sph::bin_count", Kokkos::RangePolicy<ExecutionSpace>(exec, 0, b.work()), KOKKOS_LAMBDA(const int t) {
        const int k = b.member(t), g = b.particle(t);
        const MemberData md = members(k);
        if (!md.rebuild) return;
        const int c = detail::particle_cell(x, g, md.L, nc);
        cell_of(g) = c;
        Kokkos::atomic_add(&fill(k * ncells + c), 1);
      });
  detail::cell_offsets(exec, fill, start, all_cells);
  Kokkos::parallel_for(
      "sph::bin_fill", Kokkos::RangePolicy<ExecutionSpace>(exec, 0, b.work()), KOKKOS_LAMBDA(const int t) {
        const int k = b.member(t), g = b.particle(t);
        if (!members(k).rebuild) return;
        const int c = k * ncells + cell_of(g);
        particles(start(c) + Kokkos::atomic_fetch_add(&fill(c), -1) - 1) = g;
      });
  Kokkos::parallel_for(
      "sph::bin_sort", Kokkos::RangePolicy<ExecutionSpace>(exec, 0, all_cells), KOKKOS_LAMBDA(const int c) {
        if (!members(c / ncells).rebuild) return;
        detail::sort_cell(particles, start(c), start(c + 1));
      });
  const auto counts = list.counts;
  const auto neighbors = list.neighbors;
  const int capacity = list.capacity, n = b.n;
  const int limit = overflow_limit > 0 && overflow_limit < capacity ? overflow_limit : capacity;  // (tests)
  const bool half = list.half;
  Kokkos::parallel_for(
      "sph::neighbor_list", Kokkos::RangePolicy<ExecutionSpace>(exec, 0, b.work()), KOKKOS_LAMBDA(const int t) {
        const int k = b.member(t), g = b.particle(t);
        const MemberData md = members(k);
        if (!md.rebuild) return;
        const int count = detail::neighbor_row<Box>(cl, md, k, g, n, half, capacity, x, x_ref, counts, neighbors);
        if (count > limit) Kokkos::atomic_fetch_max(&members(k).phase, kPhaseOverflow);  // kPhaseInStep < kPhaseOverflow
      });
}

// The squared displacement of particle g since a reference state, relative to the affine shear of its
// reference position: |x_g - A x_ref_g|^2 (nearest image), A = I + e e_z e_x^T with e the strain since the
// reference (the stored list's build, x_ref, or the pair list's filter, x_filter). The largest over a
// member, D^2, goes into the rebuild test (needs_rebuild); kick_drift_and_displacement (kernels/integrate.hpp)
// computes it in kick_drift's launch.
template <class Box, class MemorySpace>
KOKKOS_INLINE_FUNCTION double squared_displacement(const Box& box, const VectorView<MemorySpace>& x,
                                                   const VectorView<MemorySpace>& ref, const double strain, const int g) {
  double d[3] = {x(g, 0) - ref(g, 0), x(g, 1) - ref(g, 1), x(g, 2) - ref(g, 2) - strain * ref(g, 0)};
  box.minimum_image(d);
  return d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
}

// The largest squared displacements of a member since its build and since its filter (a reduction value).
struct DisplacementMax {
  double build = 0.0, filter = 0.0;
  KOKKOS_INLINE_FUNCTION DisplacementMax() {}
  KOKKOS_INLINE_FUNCTION void join(const DisplacementMax& o) {
    if (o.build > build) build = o.build;
    if (o.filter > filter) filter = o.filter;
  }
};

// Whether a stored list of range `list_cutoff`, built at strain e ago, can miss a pair within `cutoff` now,
// given the largest displacement D since the build (squared_displacement). With d the pair vector now and d0 the
// same image at the build, d = A d0 + (u_i - u_j), |u| <= D, so |d0| <= ||A^-1|| (|d| + 2D), and
// ||A^-1|| = (|e| + sqrt(e^2 + 4)) / 2 for a simple shear. The list is complete while
// ||A^-1|| (cutoff + 2D) < list_cutoff.
KOKKOS_INLINE_FUNCTION bool needs_rebuild(double cutoff, double list_cutoff, double e, double D) {
  const double ae = e < 0 ? -e : e;
  const double norm = 0.5 * (ae + math::sqrt(ae * ae + 4.0));
  return !(norm * (cutoff + 2.0 * D) < list_cutoff);
}

// ---- One cell, no batch: tests, benchmarks and the packing stage ----

template <class ExecutionSpace, class MemorySpace>
void build_cell_list(const ExecutionSpace& exec, double L, double range, const VectorView<MemorySpace>& x,
                     CellList<MemorySpace>& cells) {
  MemberData m;
  m.L = L;
  m.list_cutoff = range;
  build_cell_list(exec, single_member_batch<MemorySpace>(m, static_cast<int>(x.extent(0))), 1, cell_grid(L, range), x,
                  cells);
}

// The exact list of one cell within `cutoff`, through the cell list (no stored list).
template <class ExecutionSpace, class MemorySpace, class Box>
void build_neighbor_list(const ExecutionSpace& exec, const Box& box, double cutoff, const VectorView<MemorySpace>& x,
                         const CellList<MemorySpace>& cells, NeighborList<MemorySpace>& list) {
  const Batch<MemorySpace> b = single_member_batch<MemorySpace>(member_geometry(box, cutoff), static_cast<int>(x.extent(0)));
  VectorView<MemorySpace> x_ref("sph::x_ref", x.extent(0));
  build_neighbor_list<Box>(exec, b, x, cells, list, x_ref);
}

}  // namespace sph
