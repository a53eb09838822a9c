// Cell list of a cubic periodic box with Lees–Edwards awareness, rebuilt every step, and the full neighbour
// list gathered from it (each particle lists all its neighbours; no atomics in the pair loops).
//
// Cells have width w = L / nc >= cutoff, nc = floor(L / cutoff). A particle in cell (cx, cy, cz) searches the
// 3 x 3 x 3 block around it, except that a neighbour cell across an x face holds images shifted in z by the
// Lees–Edwards offset: there the z window is shifted by -(+-)delta and widened to 4 cells (delta is not a
// whole number of cells). With nc < 3 every particle is a candidate of every other (one cell, brute force).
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

// Calls visit(j) for every candidate neighbour j != i of particle i (a superset of the particles within the
// cutoff, each exactly once), in a fixed order. `seam_shift` is the Lees–Edwards offset delta (0 for plain
// periodic boxes).
template <class MemorySpace, class Visitor>
KOKKOS_INLINE_FUNCTION void for_each_candidate(const CellList<MemorySpace>& cells, const int i,
                                               const double seam_shift, Visitor&& visit) {
  const int nc = cells.nc;
  if (nc == 1) {
    const int n = static_cast<int>(cells.particles.extent(0));
    for (int j = 0; j < n; ++j)
      if (j != i) visit(j);
    return;
  }
  const int c = cells.cell_of(i);
  const int cx = c / (nc * nc), cy = (c / nc) % nc, cz = c % nc;
  const double shift_cells = seam_shift / cells.width;
  for (int ox = -1; ox <= 1; ++ox) {
    int X = cx + ox, cross = 0;
    if (X < 0) { X += nc; cross = -1; }
    if (X >= nc) { X -= nc; cross = 1; }
    // Images across +x sit at z + delta: i needs j with z_j in [z_lo - w - delta, z_lo + 2w - delta).
    int zfirst = cz - 1, zcount = 3;
    if (cross != 0) {
      zfirst = static_cast<int>(math::floor(cz - cross * shift_cells)) - 1;
      zcount = nc < 4 ? nc : 4;
    }
    for (int oy = -1; oy <= 1; ++oy) {
      const int Y = (cy + oy + nc) % nc;
      for (int k = 0; k < zcount; ++k) {
        int Z = (zfirst + k) % nc;
        if (Z < 0) Z += nc;
        const int cell = (X * nc + Y) * nc + Z;
        for (int p = cells.cell_start(cell); p < cells.cell_start(cell + 1); ++p) {
          const int j = cells.particles(p);
          if (j != i) visit(j);
        }
      }
    }
  }
}

// Full neighbour list in compressed rows: the neighbours of i are neighbors(offsets(i) .. offsets(i+1)-1),
// all j != i whose minimum-image distance is below the cutoff.
template <class MemorySpace>
struct NeighborList {
  CountView<MemorySpace> offsets;   // n + 1
  CountView<MemorySpace> counts;    // n, scratch of the build
  IndexView<MemorySpace> neighbors;
  int max_neighbors = 0;
};

template <class ExecutionSpace, class MemorySpace, class Box>
void build_neighbor_list(const ExecutionSpace& exec, const Box& box, double cutoff, const VectorView<MemorySpace>& x,
                         const CellList<MemorySpace>& cells, NeighborList<MemorySpace>& list) {
  static_assert(Kokkos::SpaceAccessibility<ExecutionSpace, MemorySpace>::accessible,
                "build_neighbor_list: the execution space cannot access the particle memory");
  const int n = static_cast<int>(x.extent(0));
  if (static_cast<int>(list.offsets.extent(0)) != n + 1) {
    list.offsets = CountView<MemorySpace>("sph::neighbor_offsets", n + 1);
    list.counts = CountView<MemorySpace>("sph::neighbor_counts", n);
  }
  auto offsets = list.offsets;
  auto counts = list.counts;
  const double cut2 = cutoff * cutoff;
  const double shift = box.seam_shift();

  // Pass 1: count.
  Kokkos::parallel_for(
      "sph::neighbor_count", Kokkos::RangePolicy<ExecutionSpace>(exec, 0, n), KOKKOS_LAMBDA(const int i) {
        int count = 0;
        for_each_candidate(cells, i, shift, [&](const int j) {
          double d[3] = {x(i, 0) - x(j, 0), x(i, 1) - x(j, 1), x(i, 2) - x(j, 2)};
          box.minimum_image(d);
          if (d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < cut2) ++count;
        });
        counts(i) = count;
      });
  int total = 0, max_count = 0;
  Kokkos::parallel_reduce(
      "sph::neighbor_max", Kokkos::RangePolicy<ExecutionSpace>(exec, 0, n),
      KOKKOS_LAMBDA(const int i, int& m) { m = counts(i) > m ? counts(i) : m; }, Kokkos::Max<int>(max_count));
  Kokkos::parallel_scan(
      "sph::neighbor_offsets", Kokkos::RangePolicy<ExecutionSpace>(exec, 0, n + 1),
      KOKKOS_LAMBDA(const int i, int& running, const bool final) {
        const int count = i < n ? counts(i) : 0;
        if (final) offsets(i) = running;
        running += count;
      },
      total);
  list.max_neighbors = max_count;
  if (static_cast<int>(list.neighbors.extent(0)) < total)
    list.neighbors = IndexView<MemorySpace>(Kokkos::view_alloc(Kokkos::WithoutInitializing, "sph::neighbors"),
                                            total + total / 8 + 64);
  auto neighbors = list.neighbors;
  // Pass 2: fill, in the same order as the count.
  Kokkos::parallel_for(
      "sph::neighbor_fill", Kokkos::RangePolicy<ExecutionSpace>(exec, 0, n), KOKKOS_LAMBDA(const int i) {
        int p = offsets(i);
        for_each_candidate(cells, i, shift, [&](const int j) {
          double d[3] = {x(i, 0) - x(j, 0), x(i, 1) - x(j, 1), x(i, 2) - x(j, 2)};
          box.minimum_image(d);
          if (d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < cut2) neighbors(p++) = j;
        });
      });
}

}  // namespace sph
