// Host entry points of the structure measurement: copy the positions to the execution space's memory and
// run kernels/structure_measure.hpp with the Lees–Edwards box of the state.
#include "engine/structure.hpp"

#include <cmath>
#include <stdexcept>

#include <Kokkos_Core.hpp>

#include "engine/build_space.hpp"
#include "pair_geometry.hpp"
#include "sphshear_config.hpp"
#include "engine/structure_compute.hpp"
#include "types.hpp"

namespace sph {

template <class E>
StructureSample measure_structure(const std::vector<double>& positions, double L, double lees_edwards_offset,
                                  double s, double h, const StructureOptions& opt, const E& exec) {
  if (positions.size() % 3 != 0)
    throw std::invalid_argument("measure_structure: positions must hold n x 3 coordinates");
  if (!(L > 0.0) || !std::isfinite(L) || !std::isfinite(lees_edwards_offset))
    throw std::invalid_argument("measure_structure: needs a finite box edge L > 0 and a finite offset");
  using M = typename E::memory_space;
  const int n = static_cast<int>(positions.size() / 3);
  const double delta = lees_edwards_offset - L * std::floor(lees_edwards_offset / L);  // in [0, L]
  const LeesEdwardsBox box{L, delta < L ? delta : 0.0, 0.0};
  VectorView<M> x("sph::structure_x", n);
  auto xh = Kokkos::create_mirror_view(x);
  for (int i = 0; i < n; ++i) {
    double r[3] = {positions[3 * i], positions[3 * i + 1], positions[3 * i + 2]};
    // Into the box as the time step wraps (kernels/integrate.hpp): the image across +x sits at z + delta.
    const double w = std::floor((r[0] + 0.5 * L) / L);
    r[0] -= w * L;
    r[2] -= w * box.offset;
    r[1] -= L * std::floor((r[1] + 0.5 * L) / L);
    r[2] -= L * std::floor((r[2] + 0.5 * L) / L);
    for (int a = 0; a < 3; ++a) xh(i, a) = r[a];
  }
  Kokkos::deep_copy(exec, x, xh);
  return compute_structure(exec, box, x, s, h, opt);
}

StructureSample measure_structure(const std::vector<double>& positions, double L, double lees_edwards_offset,
                                  double s, double h, const StructureOptions& opt) {
  return measure_structure<BuildExecutionSpace>(positions, L, lees_edwards_offset, s, h, opt);
}

#define SPHSHEAR_STRUCTURE(E)                                                                                   \
  template StructureSample measure_structure<E>(const std::vector<double>&, double, double, double, double, \
                                                const StructureOptions&, const E&);
SPHSHEAR_FOR_EACH_EXECUTION_SPACE(SPHSHEAR_STRUCTURE)
#undef SPHSHEAR_STRUCTURE

}  // namespace sph
