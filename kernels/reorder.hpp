// Particles in the order of their cells (run.reorder, src/io/config.hpp uses_reorder): after a cell list of the
// batch's members (build_cell_list), slot s of member k takes the particle that is (s - k n)-th in k's cells
// (cells in order, each sorted by slot), with its position, velocity, acceleration, density and pressure; the
// slot -> particle order moves along. Two launches: a gather into scratch, and the copy back.
#pragma once

#include <Kokkos_Core.hpp>

#include "batch.hpp"
#include "cell_list.hpp"
#include "types.hpp"

namespace sph {

template <class ExecutionSpace, class MemorySpace>
void reorder_by_cells(const ExecutionSpace& exec, const Batch<MemorySpace>& batch, const CellList<MemorySpace>& cells,
                      const Fields<MemorySpace>& fields, const Fields<MemorySpace>& scratch,
                      const IndexView<MemorySpace>& order, const IndexView<MemorySpace>& order_scratch) {
  const Batch<MemorySpace> b = batch;
  const Fields<MemorySpace> f = fields, t = scratch;
  const IndexView<MemorySpace> ord = order, ord_new = order_scratch;
  const auto particles = cells.particles;
  const auto start = cells.cell_start;
  const int ncells = cells.ncells, n = b.n;
  Kokkos::parallel_for(
      "sph::reorder_gather", Kokkos::RangePolicy<ExecutionSpace>(exec, 0, b.work()), KOKKOS_LAMBDA(const int w) {
        const int k = b.member(w), s = b.particle(w);
        const int g = particles(start(k * ncells) + (s - k * n));
        for (int a = 0; a < 3; ++a) {
          t.x(s, a) = f.x(g, a);
          t.v(s, a) = f.v(g, a);
          t.a(s, a) = f.a(g, a);
        }
        t.rho(s) = f.rho(g);
        t.p(s) = f.p(g);
        ord_new(s) = ord(g);
      });
  Kokkos::parallel_for(
      "sph::reorder_copy", Kokkos::RangePolicy<ExecutionSpace>(exec, 0, b.work()), KOKKOS_LAMBDA(const int w) {
        const int s = b.particle(w);
        for (int a = 0; a < 3; ++a) {
          f.x(s, a) = t.x(s, a);
          f.v(s, a) = t.v(s, a);
          f.a(s, a) = t.a(s, a);
        }
        f.rho(s) = t.rho(s);
        f.p(s) = t.p(s);
        ord(s) = ord_new(s);
      });
}

}  // namespace sph
