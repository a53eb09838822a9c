// Pointwise physics: the cubic spline kernel and the Tait equation of state.
#include <cmath>

#include <gtest/gtest.h>

#include "cubic_spline.hpp"
#include "eos.hpp"

namespace {

constexpr double pi = 3.14159265358979323846;

TEST(Kernel, NormalisedToOne) {
  // 4 pi int_0^2 f(q) q^2 dq = 1 with h = 1; composite Simpson on [0,1] and [1,2] (f is a cubic on each,
  // times q^2 a quintic: Simpson with many panels converges to round-off).
  auto integrand = [](double q) { return 4.0 * pi * q * q * sph::CubicSpline::f(q); };
  double total = 0.0;
  for (int piece = 0; piece < 2; ++piece) {
    const int m = 20000;
    const double a = piece, hstep = 1.0 / m;
    double s = integrand(a) + integrand(a + 1.0);
    for (int k = 1; k < m; ++k) s += (k % 2 ? 4.0 : 2.0) * integrand(a + k * hstep);
    total += s * hstep / 3.0;
  }
  EXPECT_NEAR(total, 1.0, 1e-10);
  // With h != 1 the volume integral of W(r, h) is the same.
  const double h = 2.5e-4;
  double total_h = 0.0;
  const int m = 40000;
  const double dr = 2.0 * h / m;
  for (int k = 0; k <= m; ++k) {
    const double r = k * dr;
    const double w = (k == 0 || k == m) ? 1.0 : (k % 2 ? 4.0 : 2.0);
    total_h += w * 4.0 * pi * r * r * sph::CubicSpline::W(r, h);
  }
  EXPECT_NEAR(total_h * dr / 3.0, 1.0, 1e-10);  // q = 1 falls on a node: Simpson is exact per piece up to round-off
}

TEST(Kernel, ValueAtZeroAndSupport) {
  const double h = 1.7e-3;
  EXPECT_NEAR(sph::CubicSpline::W(0.0, h), 1.0 / (pi * h * h * h), 1e-15 / (h * h * h));
  EXPECT_EQ(sph::CubicSpline::W(2.0 * h, h), 0.0);
  EXPECT_EQ(sph::CubicSpline::W(2.0 * h * (1 + 1e-15), h), 0.0);
  EXPECT_EQ(sph::CubicSpline::W(5.0 * h, h), 0.0);
  EXPECT_EQ(sph::CubicSpline::df(2.0), 0.0);
  EXPECT_EQ(sph::CubicSpline::df(3.0), 0.0);
  EXPECT_GT(sph::CubicSpline::W(1.999 * h, h), 0.0);
  // Continuity at q = 1: both branches give 1/(4 pi).
  EXPECT_NEAR(sph::CubicSpline::f(1.0), 1.0 / (4.0 * pi), 1e-16);
  EXPECT_NEAR(sph::CubicSpline::f(1.0 + 1e-12), 1.0 / (4.0 * pi), 1e-11);
}

TEST(Kernel, DerivativeMatchesFiniteDifferences) {
  for (double q = 0.01; q < 2.0; q += 0.0137) {
    const double e = 1e-6;
    const double fd = (sph::CubicSpline::f(q + e) - sph::CubicSpline::f(q - e)) / (2 * e);
    EXPECT_NEAR(sph::CubicSpline::df(q), fd, 1e-8) << "q = " << q;
  }
  // grad_factor: grad W = r_vec f'(q)/(r h^4); check d/dr W(r, h) = f'(q)/h^4 = grad_factor * r.
  const double h = 3e-4;
  for (double r = 0.05 * h; r < 2 * h; r += 0.11 * h) {
    const double e = 1e-7 * h;
    const double fd = (sph::CubicSpline::W(r + e, h) - sph::CubicSpline::W(r - e, h)) / (2 * e);
    EXPECT_NEAR(sph::CubicSpline::grad_factor(r, h) * r, fd, 1e-6 * std::fabs(fd) + 1e-3) << "r/h = " << r / h;
  }
}

// Coincident particles (r = 0, a collapsed packing) get a finite gradient factor, its limit -12 / (4 pi h^5);
// at every distance above the floor the factor is the formula's, bit for bit.
TEST(Kernel, GradientIsFiniteAtZeroDistance) {
  const double h = 2e-4;
  const double limit = -12.0 / (4.0 * pi) / (h * h * h * h * h);
  for (double r : {0.0, 1e-30 * h, 1e-12 * h, 1e-9 * h}) {
    const double g = sph::CubicSpline::grad_factor(r, h);
    EXPECT_TRUE(std::isfinite(g)) << r;
    EXPECT_NEAR(g / limit, 1.0, 1e-6) << r;
  }
  for (double r = 1e-6 * h; r < 2 * h; r *= 1.7) {
    const double ih = 1.0 / h;
    EXPECT_EQ(sph::CubicSpline::grad_factor(r, h), sph::CubicSpline::df(r * ih) / r * ih * ih * ih * ih) << r;
  }
}

// The pressure against a long-double reference sum_k C(n, k) delta^k of (1 + delta)^n - 1 (no cancellation),
// for the whole exponents the input allows and a fractional one (against expm1l(gamma log1pl(delta))), from
// delta = 1e-12 (where pow(rho/rho0, n) - 1 would keep about 4 digits) to 0.3 on both sides of rho0.
TEST(EOS, TaitPressureAccurateNearRestDensity) {
  const double rho0 = 1000.0, B = 400.0;
  for (int n = 1; n <= 15; ++n) {
    const sph::TaitEOS eos{rho0, B, static_cast<double>(n)};
    for (double delta : {1e-12, -1e-12, 3e-9, -3e-9, 1e-6, -1e-6, 2e-3, -2e-3, 0.05, -0.05, 0.3, -0.3}) {
      const double rho = rho0 * (1.0 + delta);
      const long double d = (static_cast<long double>(rho) - rho0) / rho0;  // the delta the code sees
      long double sum = 0.0L, binom = 1.0L, power = 1.0L;
      for (int k = 1; k <= n; ++k) {
        binom = binom * (n - k + 1) / k;
        power *= d;
        sum += binom * power;
      }
      const double reference = static_cast<double>(B * sum);
      EXPECT_NEAR(eos.pressure(rho), reference, 8e-16 * n * std::fabs(reference)) << "n = " << n << ", delta = " << delta;
    }
  }
  const sph::TaitEOS frac{rho0, B, 7.5};
  for (double delta : {1e-12, -1e-9, 1e-4, -0.2, 0.3}) {
    const double rho = rho0 * (1.0 + delta);
    const long double d = (static_cast<long double>(rho) - rho0) / rho0;
    const double reference = static_cast<double>(B * std::expm1(7.5L * std::log1p(d)));
    EXPECT_NEAR(frac.pressure(rho), reference, 2e-15 * std::fabs(reference)) << "delta = " << delta;
  }
  EXPECT_EQ(frac.pressure(rho0), 0.0);
}

TEST(EOS, TaitPressureAndEnergy) {
  const sph::TaitEOS eos{1000.0, 400.0, 7.0};
  EXPECT_EQ(eos.pressure(1000.0), 0.0);
  EXPECT_NEAR(eos.pressure(1010.0), 400.0 * (std::pow(1.01, 7.0) - 1.0), 1e-12);
  EXPECT_NEAR(eos.energy_per_mass(1000.0), 0.0, 1e-15);
  // de/drho = P / rho^2.
  for (double rho : {950.0, 999.0, 1000.5, 1030.0}) {
    const double e = 1e-4;
    const double fd = (eos.energy_per_mass(rho + e) - eos.energy_per_mass(rho - e)) / (2 * e);
    EXPECT_NEAR(fd, eos.pressure(rho) / (rho * rho), 1e-9) << rho;
  }
}

}  // namespace
