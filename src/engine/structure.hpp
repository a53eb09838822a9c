// The structure of a state, measured from its positions (docs/physics.md §11): g(r) on the kernel support,
// the bond-orientational order q6/Q6 with the coordination number, and the order of layers of constant x.
// Host entry points; the kernels are in kernels/structure_measure.hpp. This header includes no Kokkos.
#pragma once

#include <vector>

#include "io/structure_sample.hpp"

namespace sph {

// The structure of one cell: `positions` holds n x 3 coordinates (row-major, metres; Simulation::positions()),
// L is the box edge, lees_edwards_offset the offset delta of the images across the x faces
// (Simulation::offset(); 0 for a state at rest or plain periodic boxes; any value, taken mod L), s the
// lattice spacing and h the smoothing length. Positions outside the box are first wrapped into it with the
// Lees–Edwards rule (across an x face, z shifts by delta). Throws std::invalid_argument for a size that is
// not a multiple of 3, non-positive L, s, h or q6_cutoff, bins < 1, or a range max(2h, q6_cutoff s) not
// below L/2.
//
// On execution space E (an instantiated one: Serial, OpenMP, Cuda, HIP where enabled).
template <class E>
StructureSample measure_structure(const std::vector<double>& positions, double L, double lees_edwards_offset,
                                  double s, double h, const StructureOptions& opt = {}, const E& exec = E());

// On the execution space this build was configured for (SPHSHEAR_BACKEND).
StructureSample measure_structure(const std::vector<double>& positions, double L, double lees_edwards_offset,
                                  double s, double h, const StructureOptions& opt = {});

}  // namespace sph
