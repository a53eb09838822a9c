// One periodic SPH cell under homogeneous shear: owns the particle Views and advances them with the
// velocity Verlet scheme of docs/physics.md. Kernels come from kernels/; this class only orders them.
#pragma once

#include <cstdint>
#include <vector>

#include <Kokkos_Core.hpp>

#include "cell_list.hpp"
#include "config.hpp"
#include "run_record.hpp"
#include "sph_params.hpp"
#include "stress.hpp"
#include "types.hpp"

namespace sph {

enum class Boundary {
  LeesEdwards,  // the shear cell
  Periodic      // plain periodic in all directions (reference for tests; equal to LeesEdwards at rate 0)
};

template <class ExecutionSpace>
class Simulation {
 public:
  using execution_space = ExecutionSpace;
  using memory_space = typename ExecutionSpace::memory_space;

  explicit Simulation(const Config& config, Boundary boundary = Boundary::LeesEdwards,
                      const ExecutionSpace& exec = ExecutionSpace());

  const Config& config() const { return config_; }
  const Derived& derived() const { return derived_; }
  int n_particles() const { return n_; }

  // ---- Initial state ----
  // Simple cubic lattice x = -L/2 + (i + 1/2) s, at rest.
  void set_lattice();
  // Adds a seeded random displacement, uniform in [-amplitude, amplitude] s per component, and wraps.
  void perturb(double amplitude, std::uint64_t seed);
  // Colagrossi packing (kernels/packing.hpp) from the current positions; leaves the particles at rest and
  // reports the resting pressure of the packed state. Throws std::runtime_error if it does not converge.
  PackingOutcome pack();
  // v = u(x) = shear_rate x e_z.
  void set_streaming_velocity();
  // Positions and velocities from host arrays (n x 3, row-major); positions are wrapped into the box.
  void set_state(const std::vector<double>& x, const std::vector<double>& v);
  // Time step to use instead of derived().dt (tests), before the first step.
  void set_time_step(double dt) { dt_ = dt; }
  // Sets the step counter (tests: a strain, hence a Lees–Edwards offset, without integrating).
  void set_step(std::int64_t step) { step_ = step; }
  double time_step() const { return dt_; }

  // ---- Time integration ----
  // Densities, pressures and accelerations of the current state; call once before the first step and after
  // any set_* call.
  void prepare();
  void step();
  std::int64_t step_count() const { return step_; }
  double time() const { return static_cast<double>(step_) * dt_; }
  double strain() const { return config_.shear.shear_rate * dt_ * static_cast<double>(step_); }
  // Lees–Edwards offset delta = (shear_rate L t) mod L, from the step count.
  double offset() const;

  // ---- Measurement (all on the synchronised state: positions and velocities of the same time) ----
  StateSums sums();
  Sample sample();
  Snapshot snapshot();
  // Pressure tensors [Pa] (sums / V).
  static Tensor to_tensor(const Tensor3& t, double inv_volume);

  // ---- Access for tests and output ----
  std::vector<double> positions() const;
  std::vector<double> velocities() const;
  std::vector<double> accelerations() const;
  std::vector<double> densities() const;
  std::vector<double> pressures() const;
  // Neighbour list of the current positions as sorted index lists (rebuilt from the current state).
  std::vector<std::vector<int>> neighbor_sets();

  SPHParams params() const { return params_; }

 private:
  template <class F>
  void with_box(F&& f) const;
  void rebuild_neighbors();
  void compute_density();
  void compute_accelerations(const VectorView<memory_space>& velocity);

  Config config_;
  Derived derived_;
  Boundary boundary_;
  ExecutionSpace exec_;
  SPHParams params_;
  int n_ = 0;
  double dt_ = 0.0;
  std::int64_t step_ = 0;

  VectorView<memory_space> x_, v_, v_pred_, a_;
  ScalarView<memory_space> rho_, p_;
  CellList<memory_space> cells_;
  NeighborList<memory_space> neighbors_;
};

// The execution spaces this build instantiates Simulation for.
#ifdef KOKKOS_ENABLE_SERIAL
extern template class Simulation<Kokkos::Serial>;
#endif
#ifdef KOKKOS_ENABLE_OPENMP
extern template class Simulation<Kokkos::OpenMP>;
#endif
#ifdef KOKKOS_ENABLE_CUDA
extern template class Simulation<Kokkos::Cuda>;
#endif
#ifdef KOKKOS_ENABLE_HIP
#if KOKKOS_VERSION >= 40000
extern template class Simulation<Kokkos::HIP>;
#else
extern template class Simulation<Kokkos::Experimental::HIP>;
#endif
#endif

}  // namespace sph
