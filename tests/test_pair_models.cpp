// The pair models (kernels/pair_model.hpp: fluid.kernel, fluid.viscosity): the kernel functions' own
// properties, and the engine's density, accelerations and stress sums of every kernel and viscosity model
// against a direct sum over every pair within 2h, found by explicit image search with its own Lees–Edwards
// shifts, with the kernels and the viscous forces written out here from their formulas.
#include <cmath>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "backends.hpp"
#include "io/config.hpp"
#include "engine/pair_model_names.hpp"
#include "engine/simulation.hpp"
#include "test_util.hpp"

namespace {

constexpr double pi = 3.14159265358979323846;

// ---- The kernel functions ----------------------------------------------------------------------------

template <class K>
double normalisation() {
  // 4 pi int_0^2 q^2 f(q) dq, by Simpson's rule on 4000 intervals (f is smooth enough on [0, 2]).
  const int n = 4000;
  const double hq = 2.0 / n;
  double s = 0.0;
  for (int i = 0; i <= n; ++i) {
    const double q = i * hq, w = (i == 0 || i == n) ? 1.0 : (i % 2 ? 4.0 : 2.0);
    s += w * 4.0 * pi * q * q * K::f(q);
  }
  return s * hq / 3.0;
}

TEST(PairModels, WendlandC2IsNormalisedWithSupportTwoH) {
  EXPECT_NEAR(normalisation<sph::WendlandC2>(), 1.0, 1e-12);
  EXPECT_NEAR(normalisation<sph::CubicSpline>(), 1.0, 1e-10);  // a kink at q = 1: Simpson's error is larger
  const double h = 1.3e-4;
  EXPECT_NEAR(sph::WendlandC2::W(0.0, h), 21.0 / (16.0 * pi * h * h * h), 1e-15 / (h * h * h));
  EXPECT_EQ(sph::WendlandC2::W(2.0 * h, h), 0.0);
  EXPECT_EQ(sph::WendlandC2::W(2.5 * h, h), 0.0);
  EXPECT_EQ(sph::WendlandC2::df(2.0), 0.0);
  EXPECT_EQ(sph::WendlandC2::df(3.0), 0.0);
  EXPECT_EQ(sph::WendlandC2::df(0.0), 0.0);  // smooth at the origin
  EXPECT_GT(sph::WendlandC2::W(1.999 * h, h), 0.0);
  for (double q = 0.05; q < 2.0; q += 0.1) {
    const double e = 1e-6;
    const double fd = (sph::WendlandC2::f(q + e) - sph::WendlandC2::f(q - e)) / (2 * e);
    EXPECT_NEAR(sph::WendlandC2::df(q), fd, 1e-9) << "q = " << q;
    // Against the formula of Dehnen & Aly (2012), support H = 2h: 21 / (2 pi) (1 - r/H)^4 (1 + 4 r/H) / H^3.
    const double x = q / 2.0;
    EXPECT_NEAR(sph::WendlandC2::W(q * h, h), 21.0 / (2.0 * pi) * std::pow(1 - x, 4) * (1 + 4 * x) / std::pow(2 * h, 3),
                1e-14 / (h * h * h));
  }
}

TEST(PairModels, RegistryNamesAreTheInputChoices) {
  EXPECT_EQ(sph::kernel_function_names(), "cubic_spline, wendland_c2");
  EXPECT_EQ(sph::viscosity_model_names(), "cleary, morris");
  for (const char* k : {"cubic_spline", "wendland_c2"})
    for (const char* v : {"cleary", "morris"}) {
      sph::Config c = sph::default_config();
      c.fluid.kernel = k;
      c.fluid.viscosity = v;
      EXPECT_NO_THROW(sph::validate(c)) << k << " " << v;
      int calls = 0;
      sph::with_pair_model(k, v, [&](auto model) {
        using Model = decltype(model);
        EXPECT_EQ(std::string(Model::Kernel::name), k);
        EXPECT_EQ(std::string(Model::Viscosity::name), v);
        ++calls;
      });
      EXPECT_EQ(calls, 1);
    }
  sph::Config c = sph::default_config();
  c.fluid.kernel = "quintic";
  EXPECT_THROW(sph::validate(c), sph::ConfigError);
  c = sph::default_config();
  c.fluid.viscosity = "monaghan";
  EXPECT_THROW(sph::validate(c), sph::ConfigError);
  EXPECT_THROW(sph::with_pair_model("quintic", "cleary", [](auto) {}), std::invalid_argument);
  EXPECT_THROW(sph::with_pair_model("cubic_spline", "monaghan", [](auto) {}), std::invalid_argument);
}

// ---- The engine against a direct pair sum ----------------------------------------------------------

// W and dW/dr of the kernels, from their textbook forms (Monaghan 1992; Dehnen & Aly 2012).
double kernel_w(const std::string& kernel, double r, double h) {
  const double q = r / h;
  if (kernel == "cubic_spline") {
    const double s = 1.0 / (pi * h * h * h);
    if (q < 1.0) return s * (1.0 - 1.5 * q * q + 0.75 * q * q * q);
    if (q < 2.0) return s * 0.25 * std::pow(2.0 - q, 3);
    return 0.0;
  }
  if (q >= 2.0) return 0.0;
  return 21.0 / (16.0 * pi * h * h * h) * std::pow(1.0 - 0.5 * q, 4) * (1.0 + 2.0 * q);
}
double kernel_dw(const std::string& kernel, double r, double h) {
  const double q = r / h;
  if (kernel == "cubic_spline") {
    const double s = 1.0 / (pi * h * h * h * h);
    if (q < 1.0) return s * (-3.0 * q + 2.25 * q * q);
    if (q < 2.0) return -s * 0.75 * std::pow(2.0 - q, 2);
    return 0.0;
  }
  if (q >= 2.0) return 0.0;
  return -21.0 / (16.0 * pi * h * h * h * h) * 5.0 * q * std::pow(1.0 - 0.5 * q, 3);
}

struct Reference {
  std::vector<double> rho, a;
  double pot[9] = {}, diss[9] = {}, dissipation = 0.0;
  int pairs = 0;
};

// Density, accelerations (velocities v) and the stress sums by a direct sum over pairs and images.
Reference direct_sums(const sph::Config& c, const sph::Derived& d, const std::vector<double>& x,
                      const std::vector<double>& v, double delta) {
  const int n = static_cast<int>(x.size() / 3);
  const double L = d.L, h = d.h, m = d.mass, jump = c.shear.shear_rate * L, cut = 2.0 * h;
  const sph::FluidConfig& fl = c.fluid;
  // Every pair within 2h (i != j) with its nearest-image vectors.
  struct Pair {
    int i, j;
    double r[3], dv[3];
  };
  std::vector<Pair> pairs;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      if (i == j) continue;
      for (int kx = -1; kx <= 1; ++kx)
        for (int ky = -1; ky <= 1; ++ky)
          for (int kz = -2; kz <= 2; ++kz) {
            Pair p{i, j,
                   {x[3 * i] - x[3 * j] - kx * L, x[3 * i + 1] - x[3 * j + 1] - ky * L,
                    x[3 * i + 2] - x[3 * j + 2] - kx * delta - kz * L},
                   {v[3 * i] - v[3 * j], v[3 * i + 1] - v[3 * j + 1], v[3 * i + 2] - v[3 * j + 2] - kx * jump}};
            if (p.r[0] * p.r[0] + p.r[1] * p.r[1] + p.r[2] * p.r[2] < cut * cut) pairs.push_back(p);
          }
    }
  Reference out;
  out.rho.assign(n, m * kernel_w(fl.kernel, 0.0, h));
  for (const Pair& p : pairs) out.rho[p.i] += m * kernel_w(fl.kernel, std::sqrt(p.r[0] * p.r[0] + p.r[1] * p.r[1] + p.r[2] * p.r[2]), h);
  std::vector<double> P(n);
  for (int i = 0; i < n; ++i) P[i] = fl.B * (std::pow(out.rho[i] / fl.rho0, fl.eos_exponent) - 1.0);
  out.a.assign(3 * n, 0.0);
  for (const Pair& p : pairs) {
    const int i = p.i, j = p.j;
    const double r = std::sqrt(p.r[0] * p.r[0] + p.r[1] * p.r[1] + p.r[2] * p.r[2]);
    const double grad = kernel_dw(fl.kernel, r, h) / r;  // grad_i W_ij = grad r_ij
    const double vr = p.dv[0] * p.r[0] + p.dv[1] * p.r[1] + p.dv[2] * p.r[2];
    const double reg = r * r + fl.epsilon * h * h;
    double f_pot[3], f_diss[3];
    for (int c3 = 0; c3 < 3; ++c3) {
      f_pot[c3] = -m * m * (P[i] / (out.rho[i] * out.rho[i]) + P[j] / (out.rho[j] * out.rho[j])) * grad * p.r[c3];
      if (fl.viscosity == "cleary")  // Eq. 6 of the paper
        f_diss[c3] = m * m * fl.eta0 * fl.xi / (2.0 * out.rho[i] * out.rho[j]) * vr / reg * grad * p.r[c3];
      else  // Morris, Fox & Zhu (1997): m_i m_j (mu_i + mu_j) / (rho_i rho_j) (r . grad W) / (r^2 + eps h^2) v_ij
        f_diss[c3] = m * m * 2.0 * fl.eta0 / (out.rho[i] * out.rho[j]) * (grad * r * r) / reg * p.dv[c3];
    }
    for (int c3 = 0; c3 < 3; ++c3) out.a[3 * i + c3] += (f_pot[c3] + f_diss[c3]) / m;
    if (i < j) {
      for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b) {
          out.pot[3 * a + b] += p.r[a] * f_pot[b];
          out.diss[3 * a + b] += p.r[a] * f_diss[b];
        }
      out.dissipation -= p.dv[0] * f_diss[0] + p.dv[1] * f_diss[1] + p.dv[2] * f_diss[2];
      ++out.pairs;
    }
  }
  return out;
}

using sph::test::max_abs;

template <class E>
void expect_engine_equals_direct_sums(const std::string& kernel, const std::string& viscosity,
                                      const std::string& pair_list) {
  SCOPED_TRACE(kernel + ", " + viscosity + ", " + pair_list + " list");
  sph::Config c = sph::default_config();
  c.particles.n_per_side = 6;
  c.fluid.kernel = kernel;
  c.fluid.viscosity = viscosity;
  c.fluid.eta0 = 0.1;
  c.run.pair_list = pair_list;
  sph::Simulation<E> sim(c);
  sim.perturb(0.25, 17);
  sim.set_streaming_velocity();
  {
    // Random motion on top of the shear, so that the viscous forces are not those of a uniform shear alone.
    std::vector<double> v = sim.velocities();
    for (std::size_t q = 0; q < v.size(); ++q) v[q] += 0.2 * c.shear.shear_rate * sim.derived().s * std::sin(2.3 * q + 0.4);
    sim.set_state(sim.positions(), v);
  }
  sim.set_step(1234);  // a Lees–Edwards offset well inside (0, L)
  sim.prepare();
  const double delta = sim.offset();
  ASSERT_GT(delta, 0.05 * sim.derived().L);
  const Reference want = direct_sums(c, sim.derived(), sim.positions(), sim.velocities(), delta);
  const int n = sim.n_particles();
  EXPECT_GT(want.pairs, 10 * n);
  const std::vector<double> rho = sim.densities(), a = sim.accelerations();
  for (int i = 0; i < n; ++i) ASSERT_NEAR(rho[i], want.rho[i], 1e-13 * want.rho[i]) << "density of " << i;
  const double a_scale = max_abs(want.a);
  ASSERT_GT(a_scale, 0.0);
  for (int q = 0; q < 3 * n; ++q) ASSERT_NEAR(a[q], want.a[q], 1e-10 * a_scale) << "acceleration entry " << q;
  const sph::StateSums s = sim.sums();
  double pot_scale = 0.0, diss_scale = 0.0;
  for (int q = 0; q < 9; ++q) {
    pot_scale = std::max(pot_scale, std::fabs(want.pot[q]));
    diss_scale = std::max(diss_scale, std::fabs(want.diss[q]));
  }
  ASSERT_GT(diss_scale, 0.0);
  for (int q = 0; q < 9; ++q) {
    EXPECT_NEAR(s.potential.t[q], want.pot[q], 1e-11 * pot_scale) << "sigma^pot entry " << q;
    EXPECT_NEAR(s.dissipative.t[q], want.diss[q], 1e-11 * diss_scale) << "sigma^diss entry " << q;
  }
  EXPECT_GT(want.dissipation, 0.0);
  EXPECT_NEAR(s.dissipation, want.dissipation, 1e-11 * want.dissipation);
  // The viscous stress of Cleary's force is symmetric (f^diss along r_ij); Morris' is not, in general.
  if (viscosity == "cleary") {
    for (int a3 = 0; a3 < 3; ++a3)
      for (int b = 0; b < 3; ++b) {
        EXPECT_NEAR(s.dissipative.t[3 * a3 + b], s.dissipative.t[3 * b + a3], 1e-12 * diss_scale);
      }
  }
}

template <class E>
class PairModelEngine : public ::testing::Test {};
TYPED_TEST_SUITE(PairModelEngine, sph::test::Backends, sph::test::BackendName);

TYPED_TEST(PairModelEngine, EveryModelEqualsADirectPairSum) {
  for (const char* kernel : {"cubic_spline", "wendland_c2"})
    for (const char* viscosity : {"cleary", "morris"})
      for (const char* list : {"half", "full"}) expect_engine_equals_direct_sums<TypeParam>(kernel, viscosity, list);
}

}  // namespace
