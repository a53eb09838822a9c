// The structure of one cell on the host: runs the kernels of kernels/structure_measure.hpp on a box's positions
// and turns their sums into a StructureSample (src/io/structure_sample.hpp). Host code with Kokkos launches, kept
// out of kernels/ (which holds device code only) and out of src/engine/structure.hpp (which includes no Kokkos).
#pragma once

#include <stdexcept>
#include <string>

#include <Kokkos_Core.hpp>

#include "structure_measure.hpp"
#include "io/structure_sample.hpp"

namespace sph {

// The structure of the n particles at x (in the box, metres) with lattice spacing s and smoothing length h.
template <class ExecutionSpace, class MemorySpace, class Box>
StructureSample compute_structure(const ExecutionSpace& exec, const Box& box, const VectorView<MemorySpace>& x,
                                  const double s, const double h, const StructureOptions& opt = {}) {
  const int n = static_cast<int>(x.extent(0));
  const double L = box.L;
  if (!(L > 0.0) || !(s > 0.0) || !(h > 0.0) || opt.bins < 1 || !(opt.q6_cutoff > 0.0))
    throw std::invalid_argument("compute_structure: needs L, s, h, q6_cutoff > 0 and bins >= 1");
  StructureSample out;
  out.n_particles = n;
  out.L = L;
  out.offset = box.seam_shift();
  out.s = s;
  out.h = h;
  out.r_max = 2.0 * h;
  out.bins = opt.bins;
  out.q6_cutoff = opt.q6_cutoff;
  const double q6_range = opt.q6_cutoff * s;
  // The list is built a hair wider than the range, so that the pair test below, not the rounding of the
  // list's own pair vectors, decides about a pair at the edge (the lattice's 2s neighbours at r_max = 2h).
  const double range = math::max(out.r_max, q6_range) * (1.0 + 1e-9);
  if (!(2.0 * range < L))
    throw std::invalid_argument("compute_structure: the range max(2h, q6_cutoff s) = " + std::to_string(range) +
                                " m must be below L/2 = " + std::to_string(0.5 * L) + " m");

  // Pairs.
  PairHistogram<ExecutionSpace, MemorySpace> histogram("sph::structure_histogram", opt.bins);
  BondOrderSums sums;
  if (n > 1) {
    CellList<MemorySpace> cells;
    NeighborList<MemorySpace> list;  // full list
    build_cell_list(exec, L, range, x, cells);
    build_neighbor_list(exec, box, range, x, cells, list);
    sums = structure_pair_sums(exec, box, x, list, out.r_max, q6_range, histogram);
  }
  const auto hist = Kokkos::create_mirror_view_and_copy(Kokkos::HostSpace(), histogram);
  const double volume = L * L * L;
  const double dr = out.r_max / opt.bins;
  const double ideal = n > 0 ? n * (n / volume) * (4.0 * 3.14159265358979323846 / 3.0) * dr * dr * dr : 0.0;
  out.pair_counts.resize(opt.bins);
  out.g_r.resize(opt.bins);
  for (int b = 0; b < opt.bins; ++b) {
    out.pair_counts[b] = hist(b);
    const double shell = static_cast<double>(b + 1) * (b + 1) * (b + 1) - static_cast<double>(b) * b * b;
    out.g_r[b] = ideal > 0.0 ? hist(b) / (ideal * shell) : 0.0;
  }
  out.bonds = sums.bonds;
  out.coordination = n > 0 ? static_cast<double>(sums.bonds) / n : 0.0;
  out.q6_mean = sums.bonded > 0 ? sums.q6_sum / sums.bonded : 0.0;
  out.Q6_global =
      sums.bonds > 0 ? math::sqrt(kFourPiOver13 * sum_m_norm2(sums.q_re, sums.q_im)) / sums.bonds : 0.0;

  // Layers: n = 1 .. 2 round(L/s).
  const int modes = math::max(1, 2 * static_cast<int>(L / s + 0.5));
  ScalarView<MemorySpace> psi("sph::structure_layer_psi", modes);
  if (n > 0) layer_spectrum(exec, x, L, psi);
  const auto psi_h = Kokkos::create_mirror_view_and_copy(Kokkos::HostSpace(), psi);
  out.layer_psi.resize(modes);
  double largest = 0.0;
  for (int m = 0; m < modes; ++m) {
    out.layer_psi[m] = psi_h(m);
    largest = math::max(largest, psi_h(m));
  }
  // The harmonics 2n, 3n, ... of perfect planes reach 1 as well: the smallest n within 1e-9 of the largest.
  out.layer_order = largest;
  for (int m = 0; m < modes && n > 0; ++m)
    if (psi_h(m) >= largest - 1e-9) {
      out.layer_count = m + 1;
      break;
    }
  return out;
}

}  // namespace sph
