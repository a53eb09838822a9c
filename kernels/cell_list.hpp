// Cell list of a cubic periodic box with Lees–Edwards awareness, rebuilt every step, and the full neighbour
// list gathered from it (each particle lists all its neighbours; no atomics in the pair loops).
//
// Cells have width w = L / nc >= cutoff, nc = floor(L / cutoff). A particle in cell (cx, cy, cz) searches the
// 3 x 3 x 3 block around it, except that a neighbour cell across an x face holds images shifted in z by the
// Lees–Edwards offset: there the z window is shifted by -(+-)delta and widened to 4 cells (delta is not a
// whole number of cells). The stencil hands each candidate over with the shift of the image it sees, so the
// candidate test needs no minimum-image search. With nc < 3 every particle is a candidate of every other
// (one cell, brute force).
// Inside a cell particles are sorted by index, so neighbour lists and every sum over them come out in the
// same order on every backend and thread count.
#pragma once

#include <Kokkos_Core.hpp>

#include "math.hpp"
#include "types.hpp"

namespace sph {

template <class MemorySpace>
struct CellList {
  int nc = 1;          // cells per side
  double width = 0.0;  // L / nc
  double L = 0.0;
  IndexView<MemorySpace> cell_of;         // cell index of each particle
  CountView<MemorySpace> cell_start;      // nc^3 + 1 offsets into particles
  IndexView<MemorySpace> particles;       // particle indices sorted by (cell, index)
  CountView<MemorySpace> fill;            // scratch
};

// Number of cells per side for a box of edge L and interaction range cutoff.
inline int cells_per_side(double L, double cutoff) {
  const int nc = static_cast<int>(L / cutoff);
  return nc >= 3 ? nc : 1;
}

namespace detail {
KOKKOS_INLINE_FUNCTION int cell_coordinate(double x, double half_L, double inv_w, int nc) {
  // Truncation is floor for the non-negative values of a position in the box; the clamp catches the rest.
  int c = static_cast<int>((x + half_L) * inv_w);
  return c < 0 ? 0 : (c >= nc ? nc - 1 : c);
}
}  // namespace detail

template <class ExecutionSpace, class MemorySpace>
void build_cell_list(const ExecutionSpace& exec, double L, double cutoff, const VectorView<MemorySpace>& x,
                     CellList<MemorySpace>& cells) {
  static_assert(Kokkos::SpaceAccessibility<ExecutionSpace, MemorySpace>::accessible,
                "build_cell_list: the execution space cannot access the particle memory");
  const int n = static_cast<int>(x.extent(0));
  const int nc = cells_per_side(L, cutoff);
  const int ncells = nc * nc * nc;
  if (cells.nc != nc || static_cast<int>(cells.cell_start.extent(0)) != ncells + 1) {
    cells.cell_start = CountView<MemorySpace>("sph::cell_start", ncells + 1);
    cells.fill = CountView<MemorySpace>("sph::cell_fill", ncells);
  }
  if (static_cast<int>(cells.cell_of.extent(0)) != n) {
    cells.cell_of = IndexView<MemorySpace>("sph::cell_of", n);
    cells.particles = IndexView<MemorySpace>("sph::cell_particles", n);
  }
  cells.nc = nc;
  cells.L = L;
  cells.width = L / nc;

  // Local copies for lambda capture.
  auto cell_of = cells.cell_of;
  auto start = cells.cell_start;
  auto fill = cells.fill;
  auto particles = cells.particles;
  const double half_L = 0.5 * L, inv_w = nc / L;

  Kokkos::deep_copy(exec, fill, 0);
  Kokkos::parallel_for(
      "sph::bin_count", Kokkos::RangePolicy<ExecutionSpace>(exec, 0, n), KOKKOS_LAMBDA(const int i) {
        const int cx = detail::cell_coordinate(x(i, 0), half_L, inv_w, nc);
        const int cy = detail::cell_coordinate(x(i, 1), half_L, inv_w, nc);
        const int cz = detail::cell_coordinate(x(i, 2), half_L, inv_w, nc);
        const int c = (cx * nc + cy) * nc + cz;
        cell_of(i) = c;
        Kokkos::atomic_increment(&fill(c));
      });
  Kokkos::parallel_scan(
      "sph::bin_offsets", Kokkos::RangePolicy<ExecutionSpace>(exec, 0, ncells + 1),
      KOKKOS_LAMBDA(const int c, int& running, const bool final) {
        const int count = c < ncells ? fill(c) : 0;
        if (final) start(c) = running;
        running += count;
      });
  Kokkos::deep_copy(exec, fill, 0);
  Kokkos::parallel_for(
      "sph::bin_fill", Kokkos::RangePolicy<ExecutionSpace>(exec, 0, n), KOKKOS_LAMBDA(const int i) {
        const int c = cell_of(i);
        particles(start(c) + Kokkos::atomic_fetch_add(&fill(c), 1)) = i;
      });
  // The atomic fill leaves each cell in scheduling order: sort each (short) cell by particle index.
  Kokkos::parallel_for(
      "sph::bin_sort", Kokkos::RangePolicy<ExecutionSpace>(exec, 0, ncells), KOKKOS_LAMBDA(const int c) {
        const int b = start(c), e = start(c + 1);
        for (int k = b + 1; k < e; ++k) {
          const int v = particles(k);
          int m = k - 1;
          while (m >= b && particles(m) > v) {
            particles(m + 1) = particles(m);
            --m;
          }
          particles(m + 1) = v;
        }
      });
}

// Calls visit(j, sx, sy, sz) for every candidate neighbour j != i of particle i, with the shift s of the
// image of j that the cell stencil looks at (the image sits at x_j + s): every j within the cutoff of i comes
// with the shift of its nearest image, exactly once, in a fixed order. `seam_shift` is the Lees–Edwards
// offset delta (0 for plain periodic boxes). Needs nc >= 3. Across an x face the z window spans 4 cells; with
// nc = 3 its first and last cell are the same cell seen through two images a box length apart, and at most
// one of them can be within the cutoff (2 cutoff < L).
template <class MemorySpace, class Visitor>
KOKKOS_INLINE_FUNCTION void for_each_candidate(const CellList<MemorySpace>& cells, const int i,
                                               const double seam_shift, Visitor&& visit) {
  const int nc = cells.nc;
  const double L = cells.L;
  const int c = cells.cell_of(i);
  const int cx = c / (nc * nc), cy = (c / nc) % nc, cz = c % nc;
  const double shift_cells = seam_shift / cells.width;
  for (int ox = -1; ox <= 1; ++ox) {
    int X = cx + ox, cross = 0;
    if (X < 0) { X += nc; cross = -1; }
    if (X >= nc) { X -= nc; cross = 1; }
    const double sx = cross * L;
    // An image across +x sits at z + delta: i needs j with z_j in [z_lo - w - delta, z_lo + 2w - delta).
    int zfirst = cz - 1, zcount = 3;
    if (cross != 0) {
      zfirst = static_cast<int>(math::floor(cz - cross * shift_cells)) - 1;
      zcount = 4;
    }
    for (int oy = -1; oy <= 1; ++oy) {
      int Y = cy + oy;
      double sy = 0.0;
      if (Y < 0) { Y += nc; sy = -L; }
      if (Y >= nc) { Y -= nc; sy = L; }
      for (int k = 0; k < zcount; ++k) {
        const int Zu = zfirst + k;  // unwrapped cell index
        const int wraps = Zu >= 0 ? Zu / nc : -((-Zu + nc - 1) / nc);
        const int Z = Zu - wraps * nc;
        const double sz = cross * seam_shift + wraps * L;
        const int cell = (X * nc + Y) * nc + Z;
        const int end = cells.cell_start(cell + 1);
        for (int p = cells.cell_start(cell); p < end; ++p) {
          const int j = cells.particles(p);
          if (j != i) visit(j, sx, sy, sz);
        }
      }
    }
  }
}

// Full neighbour list: the neighbours of i are neighbor(i, 0 .. count(i)-1), all j != i whose
// minimum-image distance is below the cutoff, in the fixed candidate order of for_each_candidate. Stored
// as an n x capacity array (row i contiguous on host; with the GPU's LayoutLeft, entry k of consecutive
// particles is contiguous, so a warp's loads coalesce), filled in one pass; a row that overflows makes the
// build grow the capacity and fill again.
template <class MemorySpace>
struct NeighborList {
  CountView<MemorySpace> counts;                    // n
  Kokkos::View<int**, MemorySpace> neighbors;       // n x capacity
  int capacity = 0;
  int max_neighbors = 0;

  KOKKOS_INLINE_FUNCTION int count(const int i) const { return counts(i); }
  KOKKOS_INLINE_FUNCTION int neighbor(const int i, const int k) const { return neighbors(i, k); }
};

template <class ExecutionSpace, class MemorySpace, class Box>
void build_neighbor_list(const ExecutionSpace& exec, const Box& box, double cutoff, const VectorView<MemorySpace>& x,
                         const CellList<MemorySpace>& cells, NeighborList<MemorySpace>& list) {
  static_assert(Kokkos::SpaceAccessibility<ExecutionSpace, MemorySpace>::accessible,
                "build_neighbor_list: the execution space cannot access the particle memory");
  const int n = static_cast<int>(x.extent(0));
  if (static_cast<int>(list.counts.extent(0)) != n) list.counts = CountView<MemorySpace>("sph::neighbor_counts", n);
  if (list.capacity == 0) list.capacity = 48;
  const double cut2 = cutoff * cutoff;
  const double shift = box.seam_shift();
  for (;;) {
    if (static_cast<int>(list.neighbors.extent(0)) != n || static_cast<int>(list.neighbors.extent(1)) != list.capacity)
      list.neighbors = Kokkos::View<int**, MemorySpace>(
          Kokkos::view_alloc(Kokkos::WithoutInitializing, "sph::neighbors"), n, list.capacity);
    const auto counts = list.counts;
    const auto neighbors = list.neighbors;
    const int capacity = list.capacity;
    int max_count = 0;
    Kokkos::parallel_reduce(
        "sph::neighbor_list", Kokkos::RangePolicy<ExecutionSpace>(exec, 0, n),
        KOKKOS_LAMBDA(const int i, int& m) {
          const double xi = x(i, 0), yi = x(i, 1), zi = x(i, 2);
          int count = 0;
          // Branch-free accept: j is written to the next free slot either way and the slot is kept only
          // when j is within the cutoff (the test is unpredictable: about 1 candidate in 7 passes).
          auto accept = [&](const int j, const double r2) {
            if (count < capacity) neighbors(i, count) = j;
            count += r2 < cut2 ? 1 : 0;
          };
          if (cells.nc >= 3) {
            for_each_candidate(cells, i, shift, [&](const int j, double sx, double sy, double sz) {
              const double dx = xi - x(j, 0) - sx, dy = yi - x(j, 1) - sy, dz = zi - x(j, 2) - sz;
              accept(j, dx * dx + dy * dy + dz * dz);
            });
          } else {  // box too small for a 3 x 3 x 3 stencil: every particle is a candidate
            for (int j = 0; j < n; ++j) {
              if (j == i) continue;
              double d[3] = {xi - x(j, 0), yi - x(j, 1), zi - x(j, 2)};
              box.minimum_image(d);
              accept(j, d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
            }
          }
          counts(i) = count;
          if (count > m) m = count;
        },
        Kokkos::Max<int>(max_count));
    list.max_neighbors = max_count;
    if (max_count <= list.capacity) return;
    list.capacity = max_count + max_count / 4 + 8;  // rare: grow with room and fill again
  }
}

}  // namespace sph
