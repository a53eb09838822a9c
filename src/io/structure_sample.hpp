// The structure of one cell as plain host data: the options of the measurement and its result
// (docs/physics.md §11). No Kokkos here, so that host-only sources can hold and write a sample; the kernels
// that fill it are in kernels/structure_measure.hpp, the host entry point in src/engine/structure.hpp.
#pragma once

#include <cstdint>
#include <vector>

namespace sph {

struct StructureOptions {
  int bins = 80;           // bins of g(r) on [0, r_max), r_max = 2h
  double q6_cutoff = 1.2;  // neighbours of the bond-orientational order: r < q6_cutoff s
};

struct StructureSample {
  int n_particles = 0;
  double L = 0.0;       // box edge
  double offset = 0.0;  // Lees–Edwards offset delta in [0, L) of the sample
  double s = 0.0;       // lattice spacing (the unit of q6_cutoff and of the layer modes)
  double h = 0.0;       // smoothing length

  // Pair correlation: bin b holds the ordered pairs (i, j != i, nearest image) at r in [b dr, (b + 1) dr),
  // dr = r_max / bins; g_r[b] = pair_counts[b] / (N (N/V) 4 pi/3 ((b + 1)^3 - b^3) dr^3), which is 1 for an
  // ideal gas (up to (N - 1)/N).
  double r_max = 0.0;  // 2h, the kernel support
  int bins = 0;
  std::vector<std::int64_t> pair_counts;
  std::vector<double> g_r;

  // Steinhardt bond-orientational order l = 6 over the neighbours at r < q6_cutoff s.
  double q6_cutoff = 0.0;    // in units of s
  double q6_mean = 0.0;      // mean of q6_i over the particles with n_i > 0 (0 if none)
  double Q6_global = 0.0;    // sqrt(4 pi/13 sum_m |sum_i sum_j Y6m|^2) / N_bonds (0 if no bonds)
  double coordination = 0.0; // <n_i> over all particles
  std::int64_t bonds = 0;    // N_bonds = sum_i n_i (ordered pairs)

  // Layers of constant x: layer_psi[n - 1] = |(1/N) sum_j exp(2 pi i n x_j / L)|, n = 1 .. 2 round(L/s);
  // layer_order is the largest, at n = layer_count (the smallest n within 1e-9 of the largest: the
  // harmonics of perfect layers all reach 1).
  std::vector<double> layer_psi;
  double layer_order = 0.0;
  int layer_count = 0;
};

}  // namespace sph
