// Invariants of the time integration: pair forces sum to zero, peculiar momentum survives Lees–Edwards
// crossings, zero shear equals plain periodic boundaries bit for bit, energy is conserved without viscosity
// and balanced under shear, dimensional similarity, and agreement between backends.
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "backends.hpp"
#include "io/config.hpp"
#include "engine/simulation.hpp"

namespace {

template <class E>
class Dynamics : public ::testing::Test {};
TYPED_TEST_SUITE(Dynamics, sph::test::Backends, sph::test::BackendName);

// Adds seeded random peculiar velocities of amplitude `noise` * shear_rate * s with zero total momentum
// (a net x momentum P_x would make sum m c_z drift as -shear_rate P_x t, which is physics, not an error).
template <class E>
void add_noise(sph::Simulation<E>& sim, double noise, unsigned seed) {
  std::vector<double> x = sim.positions(), v = sim.velocities();
  std::mt19937_64 gen(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const double scale = noise * std::max(sim.config().shear.shear_rate, 1.0) * sim.derived().s;
  std::vector<double> dv(v.size());
  double mean[3] = {0, 0, 0};
  for (std::size_t k = 0; k < v.size(); ++k) {
    dv[k] = scale * u(gen);
    mean[k % 3] += dv[k] / sim.n_particles();
  }
  for (std::size_t k = 0; k < v.size(); ++k) v[k] += dv[k] - mean[k % 3];
  sim.set_state(x, v);
}

TYPED_TEST(Dynamics, PairForcesSumToZero) {
  sph::Config c = sph::default_config();
  sph::Simulation<TypeParam> sim(c);
  sim.perturb(0.2, 3);
  sim.set_streaming_velocity();
  add_noise(sim, 0.5, 4);
  sim.prepare();
  const std::vector<double> a = sim.accelerations();
  double sum[3] = {0, 0, 0}, scale = 0.0;
  for (std::size_t i = 0; i < a.size() / 3; ++i)
    for (int k = 0; k < 3; ++k) {
      sum[k] += a[3 * i + k];
      scale += std::fabs(a[3 * i + k]);
    }
  ASSERT_GT(scale, 0.0);
  for (int k = 0; k < 3; ++k) EXPECT_LT(std::fabs(sum[k]), 1e-14 * scale) << "component " << k;
}

TYPED_TEST(Dynamics, PeculiarMomentumConservedThroughCrossings) {
  sph::Config c = sph::default_config();
  c.fluid.eta0 = 1e-3;  // Re = 10: the random motion survives long enough for particles to cross the x faces
  sph::Simulation<TypeParam> sim(c);
  sim.perturb(0.25, 11);
  sim.set_streaming_velocity();
  add_noise(sim, 2.0, 12);
  sim.prepare();
  const double m = sim.derived().mass, rate = c.shear.shear_rate, L = sim.derived().L;
  auto peculiar_momentum = [&]() {
    const std::vector<double> x = sim.positions(), v = sim.velocities();
    double p[3] = {0, 0, 0};
    for (std::size_t i = 0; i < x.size() / 3; ++i) {
      p[0] += m * v[3 * i];
      p[1] += m * v[3 * i + 1];
      p[2] += m * (v[3 * i + 2] - rate * x[3 * i]);
    }
    return std::vector<double>{p[0], p[1], p[2]};
  };
  const std::vector<double> p0 = peculiar_momentum();
  std::vector<double> x_old = sim.positions();
  int crossings = 0;
  for (int k = 0; k < 400; ++k) {
    sim.step();
    const std::vector<double> x = sim.positions();
    for (std::size_t i = 0; i < x.size() / 3; ++i)
      if (std::fabs(x[3 * i] - x_old[3 * i]) > 0.5 * L) ++crossings;
    x_old = x;
  }
  ASSERT_GT(crossings, 5) << "the test needs particles crossing the x faces";
  const std::vector<double> p1 = peculiar_momentum();
  const double scale = m * sim.n_particles() * rate * L;  // momentum of the streaming profile's half
  for (int k = 0; k < 3; ++k) EXPECT_LT(std::fabs(p1[k] - p0[k]), 1e-13 * scale) << "component " << k;
}

TYPED_TEST(Dynamics, ZeroShearEqualsPlainPeriodicBitForBit) {
  sph::Config c = sph::default_config();
  c.shear.shear_rate = 0.0;
  c.fluid.eta0 = 1e-3;
  sph::Simulation<TypeParam> le(c, sph::Boundary::LeesEdwards), pe(c, sph::Boundary::Periodic);
  for (auto* sim : {&le, &pe}) {
    sim->perturb(0.3, 5);
    std::vector<double> v(3 * sim->n_particles());
    std::mt19937_64 gen(6);
    for (double& va : v) va = 0.4 * (static_cast<double>(gen() >> 11) * 0x1.0p-53 - 0.5);  // m/s, c_s = 1.67 m/s
    sim->set_state(sim->positions(), v);
    sim->prepare();
  }
  for (int k = 0; k < 150; ++k) {
    le.step();
    pe.step();
  }
  const auto xl = le.positions(), xp = pe.positions(), vl = le.velocities(), vp = pe.velocities();
  for (std::size_t i = 0; i < xl.size(); ++i) {
    ASSERT_EQ(xl[i], xp[i]) << i;
    ASSERT_EQ(vl[i], vp[i]) << i;
  }
  // The particles moved far enough to cross faces (else the comparison would be weak).
  const auto x0 = [&] { sph::Simulation<TypeParam> s(c); s.perturb(0.3, 5); return s.positions(); }();
  int crossings = 0;
  for (std::size_t i = 0; i < xl.size(); ++i)
    if (std::fabs(xl[i] - x0[i]) > 0.5 * le.derived().L) ++crossings;
  EXPECT_GT(crossings, 0);
}

// Largest relative error of E = K + sum m e(rho) over a fixed physical time, with the time step scaled.
template <class E>
double energy_error(double dt_scale, double* exchanged) {
  sph::Config c = sph::default_config();
  c.fluid.eta0 = 0.0;
  c.shear.shear_rate = 0.0;
  sph::Simulation<E> sim(c);
  sim.perturb(0.1, 21);
  sim.set_time_step(sim.time_step() * dt_scale);
  sim.prepare();
  sph::StateSums s = sim.sums();
  const double e0 = s.kinetic_energy_peculiar + s.internal_energy;
  double worst = 0.0, ke_max = 0.0;
  const int steps = static_cast<int>(std::lround(1000 / dt_scale));
  for (int k = 1; k <= steps; ++k) {
    sim.step();
    if (k % 5 == 0) {
      s = sim.sums();
      worst = std::max(worst, std::fabs(s.kinetic_energy_peculiar + s.internal_energy - e0) / e0);
      ke_max = std::max(ke_max, s.kinetic_energy_peculiar);
    }
  }
  *exchanged = ke_max / e0;
  return worst;
}

TYPED_TEST(Dynamics, EnergyConservedWithoutViscosity) {
  // eta0 = 0, no shear, perturbed lattice: velocity Verlet keeps E bounded with an error of order dt^2.
  // Measured over 1000 steps of dt = 0.25 h/c_s, checked every 5 steps: 1.11e-2 at dt, 2.8e-3 at dt/2
  // (ratio 4.0), no drift.
  double exchanged = 0.0, exchanged_half = 0.0;
  const double err = energy_error<TypeParam>(1.0, &exchanged);
  const double err_half = energy_error<TypeParam>(0.5, &exchanged_half);
  EXPECT_GT(exchanged, 0.3);  // a real exchange between kinetic and internal energy
  EXPECT_LT(err, 1.5e-2);
  EXPECT_LT(err_half, 4e-3);
  // Second order: halving dt divides the error by about 4.
  EXPECT_GT(err / err_half, 3.0);
  EXPECT_LT(err / err_half, 5.5);
  this->RecordProperty("relative_energy_error_dt", std::to_string(err));
  this->RecordProperty("relative_energy_error_half_dt", std::to_string(err_half));
}

TYPED_TEST(Dynamics, EnergyBalanceUnderShear) {
  // d(K_pec + U)/dt = shear_rate V S_tot - D: integrate both sides over the run (trapezoid rule).
  sph::Config c = sph::default_config();
  sph::Simulation<TypeParam> sim(c);
  sim.perturb(0.2, 31);
  sim.set_streaming_velocity();
  sim.prepare();
  const double rate = c.shear.shear_rate, dt = sim.time_step();
  auto power = [&](const sph::StateSums& s) {
    const double sigma_xz = s.kinetic(0, 2) + s.potential(0, 2) + s.dissipative(0, 2);  // sums, x V
    return -rate * sigma_xz;  // shear_rate V S_tot with S_tot = -sigma_xz
  };
  sph::StateSums s = sim.sums();
  const double e0 = s.kinetic_energy_peculiar + s.internal_energy;
  double work = 0.0, dissipated = 0.0, p_prev = power(s), d_prev = s.dissipation;
  for (int k = 0; k < 1000; ++k) {
    sim.step();
    s = sim.sums();
    const double p = power(s), d = s.dissipation;
    work += 0.5 * dt * (p + p_prev);
    dissipated += 0.5 * dt * (d + d_prev);
    p_prev = p;
    d_prev = d;
  }
  const double change = s.kinetic_energy_peculiar + s.internal_energy - e0;
  ASSERT_GT(work, 0.0);
  EXPECT_GT(dissipated, 0.5 * work);
  const double imbalance = std::fabs(work - dissipated - change) / work;
  EXPECT_LT(imbalance, 2e-3) << "work " << work << ", dissipated " << dissipated << ", change " << change;
  this->RecordProperty("energy_imbalance", std::to_string(imbalance));
}

// Normalised stress tensors (by Sigma_shear) after 100 steps from the packed perturbed lattice.
template <class E>
std::vector<double> normalised_stress(double s, double rate, double eta0, double B, bool perturbed) {
  sph::Config c = sph::default_config();
  c.particles.spacing = s;
  c.shear.shear_rate = rate;
  c.fluid.eta0 = eta0;
  c.fluid.B = B;
  sph::Simulation<E> sim(c);
  if (perturbed) {
    sim.perturb(0.2, 41);
    sim.pack();
  }
  sim.set_streaming_velocity();
  sim.prepare();
  for (int k = 0; k < 100; ++k) sim.step();
  const sph::Sample smp = sim.sample();
  std::vector<double> out;
  const double scale = rate * eta0;
  for (const auto* t : {&smp.stress_kinetic, &smp.stress_potential, &smp.stress_dissipative})
    for (double x : *t) out.push_back(x / scale);
  return out;
}

TYPED_TEST(Dynamics, DimensionalSimilarity) {
  // Equal (Re, Ma) = (0.1, 0.005976): equal normalised stresses.
  struct P { double s, rate, eta0, B; };
  const P cases[] = {{1e-4, 1e2, 1e-2, 4e2}, {1e-5, 1e3, 1e-3, 4e2}, {1e-4, 1e3, 1e-1, 4e4}, {1e-3, 10, 1e-1, 4e2}};
  for (bool perturbed : {true, false}) {
    std::vector<std::vector<double>> results;
    for (const P& p : cases) results.push_back(normalised_stress<TypeParam>(p.s, p.rate, p.eta0, p.B, perturbed));
    // Scale of each tensor: its largest normalised component in the first case (the kinetic part of the
    // perfect lattice is round-off only, so it is compared against the potential part's scale).
    double scale[3];
    for (int t = 0; t < 3; ++t) {
      scale[t] = 0.0;
      for (int k = 0; k < 9; ++k) scale[t] = std::max(scale[t], std::fabs(results[0][9 * t + k]));
    }
    if (!perturbed) scale[0] = std::max(scale[0], scale[1]);
    for (std::size_t r = 1; r < results.size(); ++r)
      for (int t = 0; t < 3; ++t)
        for (int k = 0; k < 9; ++k)
          EXPECT_NEAR(results[r][9 * t + k], results[0][9 * t + k], 1e-8 * scale[t])
              << (perturbed ? "perturbed" : "lattice") << " case " << r << " tensor " << t << " component " << k;
  }
}

#ifdef KOKKOS_ENABLE_OPENMP
// A threaded backend against Serial, and against itself run again (runs repeat bit for bit).
template <class E>
class ThreadedDynamics : public ::testing::Test {};
TYPED_TEST_SUITE(ThreadedDynamics, sph::test::ThreadedBackends, sph::test::BackendName);

TYPED_TEST(ThreadedDynamics, AgreesWithSerialAndRunsRepeat) {
  sph::Config c = sph::default_config();
  auto run = [&](auto exec) {
    using E = decltype(exec);
    sph::Simulation<E> sim(c);
    sim.perturb(0.2, 51);
    sim.set_streaming_velocity();
    sim.prepare();
    for (int k = 0; k < 200; ++k) sim.step();
    std::vector<double> out = sim.positions();
    const std::vector<double> v = sim.velocities();
    out.insert(out.end(), v.begin(), v.end());
    return out;
  };
  const std::vector<double> serial = run(Kokkos::Serial()), openmp = run(TypeParam()),
                            openmp2 = run(TypeParam());
  const double L = sph::derive(c).L, vscale = c.shear.shear_rate * sph::derive(c).L;
  const std::size_t half = serial.size() / 2;
  for (std::size_t i = 0; i < serial.size(); ++i) {
    const double scale = i < half ? L : vscale;
    ASSERT_NEAR(serial[i], openmp[i], 1e-12 * scale) << i;
    ASSERT_EQ(openmp[i], openmp2[i]) << i;
  }
}
#endif

}  // namespace
