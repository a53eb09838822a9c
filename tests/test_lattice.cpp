// Reference values on the simple cubic lattice (h = s, xi = 23.9, eps = 0.01; docs/physics.md), the
// Lees–Edwards seam under an affine shear of the lattice, and the stress of static and affine states.
#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "backends.hpp"
#include "cell_list.hpp"
#include "io/config.hpp"
#include "packing.hpp"
#include "pair_geometry.hpp"
#include "engine/simulation.hpp"

namespace {

template <class E>
class Lattice : public ::testing::Test {};
TYPED_TEST_SUITE(Lattice, sph::test::Backends, sph::test::BackendName);

constexpr double kRhoLattice = 0.99997247;  // rho_i / rho0 on the perfect lattice, h = s

TYPED_TEST(Lattice, PerfectLatticeDensityAndNoGradient) {
  sph::Config c = sph::default_config();
  sph::Simulation<TypeParam> sim(c);
  sim.prepare();
  for (double rho : sim.densities()) ASSERT_NEAR(rho / c.fluid.rho0, kRhoLattice, 5e-9);
  // Packing stops at once: grad Gamma = 0 to round-off.
  const sph::PackingOutcome p = sim.pack();
  EXPECT_EQ(p.steps, 0);
  EXPECT_TRUE(p.converged);
  EXPECT_LT(p.max_grad_gamma, 1e-13);
  EXPECT_NEAR(p.mean_gamma, kRhoLattice, 5e-9);
  // Accelerations vanish on the lattice at rest without shear (every pair force is balanced by its mirror
  // pair; with a shear rate the particles at rest would feel the viscous drag of the seam's velocity jump).
  c.shear.shear_rate = 0.0;
  sph::Simulation<TypeParam> rest(c);
  rest.prepare();
  const double a_scale = c.fluid.B / (c.fluid.rho0 * c.particles.spacing);
  for (double a : rest.accelerations()) ASSERT_LT(std::fabs(a), 1e-12 * a_scale);
}

// grad Gamma and Gamma of every particle with the Lees–Edwards box in units of s.
template <class E>
void gamma_field(const std::vector<double>& xs, double n, double offset_s, std::vector<double>& gamma,
                 std::vector<double>& grad_norm) {
  using M = typename E::memory_space;
  const int np = static_cast<int>(xs.size() / 3);
  sph::VectorView<M> x("x", np), grad("grad", np);
  sph::ScalarView<M> g("gamma", np);
  auto xh = Kokkos::create_mirror_view(x);
  for (int i = 0; i < np; ++i)
    for (int a = 0; a < 3; ++a) xh(i, a) = xs[3 * i + a];
  Kokkos::deep_copy(x, xh);
  const sph::LeesEdwardsBox box{n, offset_s, 0.0};
  sph::CellList<M> cells;
  sph::NeighborList<M> list;
  E exec;
  sph::build_cell_list(exec, n, 2.0, x, cells);
  sph::build_neighbor_list(exec, box, 2.0, x, cells, list);
  sph::compute_packing_field(exec, box, 1.0, x, list, grad, g);
  auto gh = Kokkos::create_mirror_view_and_copy(Kokkos::HostSpace(), g);
  auto dh = Kokkos::create_mirror_view_and_copy(Kokkos::HostSpace(), grad);
  gamma.resize(np);
  grad_norm.resize(np);
  for (int i = 0; i < np; ++i) {
    gamma[i] = gh(i);
    grad_norm[i] = std::sqrt(dh(i, 0) * dh(i, 0) + dh(i, 1) * dh(i, 1) + dh(i, 2) * dh(i, 2));
  }
}

TYPED_TEST(Lattice, AffinelyShearedLatticeKeepsDensityAcrossTheSeam) {
  const int n = 10;
  for (double strain : {0.0, 0.013, 0.1, 0.25, 0.37, 0.5, 0.999, 1.7, 3.3}) {
    // z += strain x on the lattice in units of s; the Lees–Edwards offset is strain L mod L.
    std::vector<double> xs;
    for (int ix = 0; ix < n; ++ix)
      for (int iy = 0; iy < n; ++iy)
        for (int iz = 0; iz < n; ++iz) {
          const double x = ix + 0.5 - 0.5 * n, y = iy + 0.5 - 0.5 * n;
          double z = iz + 0.5 - 0.5 * n + strain * x;
          z -= n * std::floor((z + 0.5 * n) / n);
          xs.insert(xs.end(), {x, y, z});
        }
    const double L = n, offset = L * (strain * 1.0 - std::floor(strain));
    std::vector<double> gamma, grad;
    gamma_field<TypeParam>(xs, n, offset, gamma, grad);
    for (int i = 0; i < n * n * n; ++i) {
      ASSERT_NEAR(gamma[i], gamma[0], 1e-13) << "strain " << strain << " particle " << i;
      ASSERT_LT(grad[i], 1e-13) << "strain " << strain << " particle " << i;
    }
    if (strain == 0.0) {
      EXPECT_NEAR(gamma[0], kRhoLattice, 5e-9);
    }
  }
}

TYPED_TEST(Lattice, ShearedLatticeDensityThroughTheSimulationClock) {
  // The same check through Simulation: the offset comes from the step count (strain = rate dt step).
  sph::Config c = sph::default_config();
  const sph::Derived d = sph::derive(c);
  for (double strain : {0.21, 0.5, 2.93}) {
    sph::Simulation<TypeParam> sim(c);
    std::vector<double> x = sim.positions(), v(x.size(), 0.0);
    for (std::size_t i = 0; i < x.size() / 3; ++i) x[3 * i + 2] += strain * x[3 * i];
    sim.set_state(x, v);  // wraps z into the box
    sim.set_time_step(strain / (c.shear.shear_rate * 7));
    sim.set_step(7);
    EXPECT_NEAR(sim.offset(), d.L * (strain - std::floor(strain)), 1e-15);
    sim.prepare();
    // All equal (the sheared lattice is another lattice: its density differs from the unsheared one).
    const std::vector<double> rho = sim.densities();
    for (double r : rho) ASSERT_NEAR(r / rho[0], 1.0, 1e-13) << "strain " << strain;
  }
}

TYPED_TEST(Lattice, StaticLatticePotentialStress) {
  // sigma_pot = 1.02004 P (rho0/rho)^2 I on the lattice at rest, for any stiffness and spacing.
  for (double B : {4e2, 4e4}) {
    sph::Config c = sph::default_config();
    c.fluid.B = B;
    c.particles.spacing = 1e-3;
    c.shear.shear_rate = 0.0;  // at rest in the lab frame is at rest in the peculiar frame only without shear
    sph::Simulation<TypeParam> sim(c);
    sim.prepare();
    const sph::Sample s = sim.sample();
    const double rho = sim.densities()[0], P = sim.pressures()[0];
    const double expect = 1.02004 * P * std::pow(c.fluid.rho0 / rho, 2);
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) {
        const double value = s.stress_potential[3 * a + b];
        if (a == b) {
          EXPECT_NEAR(value / expect, 1.0, 1e-5) << a;
        } else {
          EXPECT_LT(std::fabs(value), 1e-12 * std::fabs(expect)) << a << b;
        }
      }
    // Kinetic and dissipative parts vanish at rest.
    for (int k = 0; k < 9; ++k) {
      EXPECT_EQ(s.stress_kinetic[k], 0.0);
      EXPECT_EQ(s.stress_dissipative[k], 0.0);
    }
  }
}

TYPED_TEST(Lattice, AffineShearDissipativeStress) {
  // v = shear_rate x e_z on the axis-aligned lattice: S_diss / Sigma_shear = 0.84593 (rho0/rho)^2.
  for (double rate : {1.0, 1000.0}) {
    sph::Config c = sph::default_config();
    c.shear.shear_rate = rate;
    sph::Simulation<TypeParam> sim(c);
    sim.set_streaming_velocity();
    sim.prepare();
    const sph::Sample s = sim.sample();
    const double rho = sim.densities()[0];
    const double S_diss = -s.stress_dissipative[0 * 3 + 2];
    const double ratio = S_diss / (rate * c.fluid.eta0);
    EXPECT_NEAR(ratio / std::pow(c.fluid.rho0 / rho, 2), 0.84593, 1e-5 * 0.84593);
    // The tensor is symmetric, and the peculiar velocity of the streaming field is zero.
    EXPECT_NEAR(s.stress_dissipative[2 * 3 + 0], s.stress_dissipative[0 * 3 + 2], 1e-12 * std::fabs(S_diss));
    for (int k = 0; k < 9; ++k) EXPECT_LT(std::fabs(s.stress_kinetic[k]), 1e-20);
  }
}

}  // namespace
