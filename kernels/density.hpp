// Density by summation with the self term, rho_i = m sum_j W_ij, and the Tait pressure P_i = P(rho_i).
#pragma once

#include <Kokkos_Core.hpp>

#include "cell_list.hpp"
#include "cubic_spline.hpp"
#include "sph_params.hpp"
#include "types.hpp"

namespace sph {

template <class ExecutionSpace, class MemorySpace, class Box>
void compute_density(const ExecutionSpace& exec, const Box& box, const SPHParams& params,
                     const VectorView<MemorySpace>& x, const NeighborList<MemorySpace>& list,
                     const ScalarView<MemorySpace>& rho, const ScalarView<MemorySpace>& pressure) {
  const int n = static_cast<int>(x.extent(0));
  const NeighborList<MemorySpace> nl = list;
  const double m = params.mass, h = params.h;
  const TaitEOS eos = params.eos;
  Kokkos::parallel_for(
      "sph::density", Kokkos::RangePolicy<ExecutionSpace>(exec, 0, n), KOKKOS_LAMBDA(const int i) {
        double sum = CubicSpline::W(0.0, h);
        for (int k = 0; k < nl.count(i); ++k) {
          const int j = nl.neighbor(i, k);
          double d[3] = {x(i, 0) - x(j, 0), x(i, 1) - x(j, 1), x(i, 2) - x(j, 2)};
          box.minimum_image(d);
          sum += CubicSpline::W(math::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]), h);
        }
        rho(i) = m * sum;
        pressure(i) = eos.pressure(rho(i));
      });
}

}  // namespace sph
