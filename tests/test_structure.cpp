// The structure measurement (kernels/structure_measure.hpp, src/engine/structure.hpp; docs/physics.md §11): Y_6m
// against std::sph_legendre; the simple cubic lattice (shell counts of g(r), q6 = Q6 = 1/(2 sqrt 2),
// coordination 6, layers); random positions in Lees–Edwards boxes against an all-pairs, all-images host
// reference; the ideal gas's g(r) = 1; the Lees–Edwards wrap of positions outside the box.
#include <algorithm>
#include <cmath>
#include <complex>
#include <cstdint>
#include <random>
#include <stdexcept>
#include <vector>

#include <gtest/gtest.h>

#include "backends.hpp"
#include "engine/device_emulation.hpp"
#include "pair_geometry.hpp"
#include "engine/structure.hpp"
#include "engine/structure_compute.hpp"

namespace {

template <class E>
class Structure : public ::testing::Test {};
TYPED_TEST_SUITE(Structure, sph::test::Backends, sph::test::BackendName);

constexpr double kPi = 3.14159265358979323846;

// Y_6m(theta, phi), m = -6 .. 6, from the standard library: sph_legendre(l, m, theta) = Y_lm(theta, 0) with
// the Condon–Shortley phase, and Y_l,-m = (-1)^m conj(Y_lm).
std::complex<double> y6(int m, double theta, double phi) {
  const int am = std::abs(m);
  const std::complex<double> y = std::sph_legendre(6, am, theta) * std::polar(1.0, am * phi);
  return m >= 0 ? y : (am % 2 == 0 ? 1.0 : -1.0) * std::conj(y);
}

// The simple cubic lattice x = -L/2 + (i + 1/2) s, n per side, optionally sheared affinely (z += strain x).
std::vector<double> lattice(int n, double s, double strain = 0.0) {
  std::vector<double> xs;
  for (int ix = 0; ix < n; ++ix)
    for (int iy = 0; iy < n; ++iy)
      for (int iz = 0; iz < n; ++iz) {
        const double x = (ix + 0.5 - 0.5 * n) * s, y = (iy + 0.5 - 0.5 * n) * s, z = (iz + 0.5 - 0.5 * n) * s;
        xs.insert(xs.end(), {x, y, z + strain * x});
      }
  return xs;
}

std::vector<double> random_positions(int n, double L, std::uint64_t seed) {
  std::mt19937_64 gen(seed);
  std::uniform_real_distribution<double> u(-0.5 * L, 0.5 * L);
  std::vector<double> xs(3 * n);
  for (double& c : xs) c = u(gen);
  return xs;
}

// ---- Brute-force host reference ----

struct Reference {
  std::vector<std::int64_t> counts;
  std::vector<double> g;
  double q6_mean = 0.0, Q6 = 0.0, coordination = 0.0;
  std::int64_t bonds = 0;
  std::vector<double> psi;
  double layer_order = 0.0;
  int layer_count = 0;
};

// All ordered pairs (i, j) and all images of j within r_max: image (a, b, c) sits at x_j + a L, y_j + b L and
// z_j + a delta wrapped into [-L/2, L/2), + c L (a, b, c in -1 .. 1 reach every image within L/2 of a point
// of the box). Positions in the box.
Reference brute_force(const std::vector<double>& xs, double L, double delta, double s, double h, int bins,
                      double q6_cutoff) {
  const int n = static_cast<int>(xs.size() / 3);
  const double r_max = 2.0 * h, dr = r_max / bins, q6_range = q6_cutoff * s;
  Reference ref;
  ref.counts.assign(bins, 0);
  std::vector<std::complex<double>> global(13);
  double q6_sum = 0.0;
  int bonded = 0;
  for (int i = 0; i < n; ++i) {
    std::vector<std::complex<double>> q(13);
    int n_i = 0;
    for (int j = 0; j < n; ++j)
      for (int a = -1; a <= 1; ++a) {
        double zs = xs[3 * j + 2] + a * delta;
        zs -= L * std::floor((zs + 0.5 * L) / L);
        for (int b = -1; b <= 1; ++b)
          for (int c = -1; c <= 1; ++c) {
            if (j == i && a == 0 && b == 0 && c == 0) continue;
            const double d[3] = {xs[3 * i] - (xs[3 * j] + a * L), xs[3 * i + 1] - (xs[3 * j + 1] + b * L),
                                 xs[3 * i + 2] - (zs + c * L)};
            const double r = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
            if (r < r_max) {
              const int bin = static_cast<int>(std::floor(r / dr));
              if (bin < bins) ++ref.counts[bin];
            }
            if (r < q6_range) {
              const double theta = std::atan2(std::hypot(d[0], d[1]), d[2]), phi = std::atan2(d[1], d[0]);
              for (int m = -6; m <= 6; ++m) q[m + 6] += y6(m, theta, phi);
              ++n_i;
            }
          }
      }
    if (n_i > 0) {
      double norm2 = 0.0;
      for (int m = 0; m < 13; ++m) {
        norm2 += std::norm(q[m] / static_cast<double>(n_i));
        global[m] += q[m];
      }
      q6_sum += std::sqrt(4.0 * kPi / 13.0 * norm2);
      ++bonded;
      ref.bonds += n_i;
    }
  }
  ref.q6_mean = bonded > 0 ? q6_sum / bonded : 0.0;
  double global2 = 0.0;
  for (const auto& v : global) global2 += std::norm(v);
  ref.Q6 = ref.bonds > 0 ? std::sqrt(4.0 * kPi / 13.0 * global2) / ref.bonds : 0.0;
  ref.coordination = static_cast<double>(ref.bonds) / n;
  const double rho = n / (L * L * L);
  for (int b = 0; b < bins; ++b) {
    const double shell = 4.0 * kPi / 3.0 * (std::pow((b + 1) * dr, 3) - std::pow(b * dr, 3));
    ref.g.push_back(ref.counts[b] / (n * rho * shell));
  }
  const int modes = 2 * static_cast<int>(std::lround(L / s));
  for (int k = 1; k <= modes; ++k) {
    std::complex<double> sum = 0.0;
    for (int j = 0; j < n; ++j) sum += std::exp(std::complex<double>(0.0, 2.0 * kPi * k * xs[3 * j] / L));
    ref.psi.push_back(std::abs(sum) / n);
  }
  const auto largest = std::max_element(ref.psi.begin(), ref.psi.end());
  ref.layer_order = *largest;
  ref.layer_count = static_cast<int>(largest - ref.psi.begin()) + 1;
  return ref;
}

void expect_relative(double value, double reference, double tolerance, const char* what) {
  EXPECT_NEAR(value, reference, tolerance * std::fabs(reference)) << what;
}

// ---- Tests ----

TEST(StructureHarmonics, SphericalHarmonicsMatchStdSphLegendre) {
  std::mt19937_64 gen(7);
  std::normal_distribution<double> normal;
  std::vector<std::vector<double>> directions = {{0, 0, 1}, {0, 0, -1}, {1, 0, 0}, {0, 1, 0}, {1, 1, 1}, {-1, 2, -3}};
  for (int k = 0; k < 200; ++k) directions.push_back({normal(gen), normal(gen), normal(gen)});
  for (const auto& v : directions) {
    const double r = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    const double u[3] = {v[0] / r, v[1] / r, v[2] / r};
    double re[7], im[7];
    sph::spherical_harmonics_6(u, re, im);
    const double theta = std::atan2(std::hypot(u[0], u[1]), u[2]), phi = std::atan2(u[1], u[0]);
    for (int m = 0; m <= 6; ++m) {
      const std::complex<double> y = y6(m, theta, phi);
      // |Y_6m| <= sqrt(13/(4 pi)) = 1.02: an absolute bound is a relative one at the scale of the sums.
      EXPECT_NEAR(re[m], y.real(), 1e-13) << "m = " << m;
      EXPECT_NEAR(im[m], y.imag(), 1e-13) << "m = " << m;
    }
  }
}

// (a) Simple cubic lattice, n = 10, s = 1e-4 m, h = s; Lees–Edwards offsets 0 and 3 s (a whole number of
// spacings keeps the lattice perfect across the seam).
TYPED_TEST(Structure, SimpleCubicLattice) {
  const int n = 10, N = n * n * n;
  const double s = 1e-4, h = s, L = n * s;
  const std::vector<double> xs = lattice(n, s);
  // Simple cubic: the 6 neighbours at +-s e_a give q6 = 1/(2 sqrt 2) (sum over m of |mean Y_6m|^2 evaluated
  // by std::sph_legendre below, not taken from the code).
  std::vector<std::complex<double>> q(13);
  const double axes[6][3] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  for (const auto& e : axes)
    for (int m = -6; m <= 6; ++m)
      q[m + 6] += y6(m, std::atan2(std::hypot(e[0], e[1]), e[2]), std::atan2(e[1], e[0])) / 6.0;
  double norm2 = 0.0;
  for (const auto& v : q) norm2 += std::norm(v);
  const double q6_sc = std::sqrt(4.0 * kPi / 13.0 * norm2);
  ASSERT_NEAR(q6_sc, 1.0 / (2.0 * std::sqrt(2.0)), 1e-14);
  ASSERT_NEAR(q6_sc, 0.35355339, 1e-8);

  for (const double offset : {0.0, 3.0 * s}) {
    SCOPED_TRACE(offset);
    // 75 bins: r = s, sqrt2 s and sqrt3 s fall inside bins 37, 53 and 64 (37.5, 53.03 and 64.95 bin widths);
    // with the default 80, r = s is the edge between bins 39 and 40 and round-off splits the shell.
    sph::StructureOptions opt;
    opt.bins = 75;
    const sph::StructureSample st = sph::measure_structure<TypeParam>(xs, L, offset, s, h, opt);
    ASSERT_EQ(st.bins, 75);
    ASSERT_EQ(static_cast<int>(st.pair_counts.size()), 75);
    EXPECT_EQ(st.n_particles, N);
    EXPECT_DOUBLE_EQ(st.r_max, 2.0 * h);
    for (int b = 0; b < 74; ++b) {
      const std::int64_t expected = b == 37 ? 6 * N : b == 53 ? 12 * N : b == 64 ? 8 * N : 0;
      EXPECT_EQ(st.pair_counts[b], expected) << "bin " << b;
    }
    // The last bin, [1.9733 s, 2 s), can only hold the 6 neighbours at 2 s = r_max that round-off puts a hair
    // inside the support.
    EXPECT_LE(st.pair_counts[74], 6 * N);
    // g of the first shell: 6 N pairs over N (N/V) of the shell's volume.
    const double dr = 2.0 * h / 75;
    const double shell = 4.0 * kPi / 3.0 * (std::pow(38 * dr, 3) - std::pow(37 * dr, 3));
    expect_relative(st.g_r[37], 6.0 * N / (N * (N / (L * L * L)) * shell), 1e-12, "g at r = s");

    EXPECT_NEAR(st.q6_mean, q6_sc, 1e-12);
    EXPECT_NEAR(st.Q6_global, q6_sc, 1e-12);
    EXPECT_EQ(st.coordination, 6.0);
    EXPECT_EQ(st.bonds, 6 * N);
    EXPECT_DOUBLE_EQ(st.q6_cutoff, 1.2);

    ASSERT_EQ(static_cast<int>(st.layer_psi.size()), 20);
    EXPECT_EQ(st.layer_count, 10);
    EXPECT_NEAR(st.layer_order, 1.0, 1e-12);
    EXPECT_NEAR(st.layer_psi[19], 1.0, 1e-12);  // the harmonic n = 20 of the same planes
    for (int k = 1; k <= 20; ++k) {
      if (k == 10 || k == 20) continue;
      EXPECT_LT(st.layer_psi[k - 1], 1e-12) << "n = " << k;
    }
  }

  // The default 80 bins: the first shell lies on the edge of bins 39 and 40, both together hold it.
  const sph::StructureSample st80 = sph::measure_structure<TypeParam>(xs, L, 0.0, s, h);
  ASSERT_EQ(static_cast<int>(st80.g_r.size()), 80);
  EXPECT_EQ(st80.pair_counts[39] + st80.pair_counts[40], 6 * N);
}

// The affinely sheared lattice (z += strain x, delta = strain L mod L) keeps its planes of constant x.
TYPED_TEST(Structure, ShearedLatticeKeepsItsLayers) {
  const int n = 10;
  const double s = 1e-4, L = n * s;
  for (const double strain : {0.13, 0.37, 0.81}) {
    SCOPED_TRACE(strain);
    const double delta = L * (strain - std::floor(strain));
    const sph::StructureSample st = sph::measure_structure<TypeParam>(lattice(n, s, strain), L, delta, s, s);
    EXPECT_EQ(st.layer_count, 10);
    EXPECT_NEAR(st.layer_order, 1.0, 1e-12);
    // Every particle sees the same neighbourhood through the seam: all q6_i equal, so q6_mean = Q6.
    EXPECT_NEAR(st.q6_mean, st.Q6_global, 1e-12);
    EXPECT_EQ(st.coordination, std::round(st.coordination));
  }
}

// (b) Random positions in Lees–Edwards boxes against the brute-force reference: a box with the cell stencil
// (L = 8 s, range 2.6 s: 6 cells per side) and one too small for it (L = 5 s, range 2.4 s: brute force), with
// offsets below and above L/2.
TYPED_TEST(Structure, RandomLeesEdwardsEqualsBruteForce) {
  const double s = 1e-4;
  struct Case {
    int n_side;
    double h_over_s, offset_over_L, q6_cutoff;
    int bins;
    std::uint64_t seed;
  };
  for (const Case c : {Case{8, 1.3, 0.37, 1.2, 80, 11}, Case{8, 1.3, 0.81, 1.5, 64, 12},
                       Case{5, 1.2, 0.63, 1.2, 80, 13}, Case{5, 1.2, 0.0, 2.4, 50, 14}}) {
    SCOPED_TRACE(c.seed);
    const double L = c.n_side * s, h = c.h_over_s * s, delta = c.offset_over_L * L;
    const int N = c.n_side * c.n_side * c.n_side;
    const std::vector<double> xs = random_positions(N, L, c.seed);
    sph::StructureOptions opt;
    opt.bins = c.bins;
    opt.q6_cutoff = c.q6_cutoff;
    const sph::StructureSample st = sph::measure_structure<TypeParam>(xs, L, delta, s, h, opt);
    const Reference ref = brute_force(xs, L, delta, s, h, c.bins, c.q6_cutoff);
    ASSERT_EQ(st.pair_counts.size(), ref.counts.size());
    for (int b = 0; b < c.bins; ++b) {
      EXPECT_EQ(st.pair_counts[b], ref.counts[b]) << "bin " << b;
      expect_relative(st.g_r[b], ref.g[b], 1e-12, "g(r)");
    }
    EXPECT_GT(ref.bonds, 0);
    EXPECT_EQ(st.bonds, ref.bonds);
    expect_relative(st.coordination, ref.coordination, 1e-12, "coordination");
    expect_relative(st.q6_mean, ref.q6_mean, 1e-12, "q6_mean");
    expect_relative(st.Q6_global, ref.Q6, 1e-12, "Q6_global");
    ASSERT_EQ(st.layer_psi.size(), ref.psi.size());
    for (std::size_t k = 0; k < ref.psi.size(); ++k) expect_relative(st.layer_psi[k], ref.psi[k], 1e-12, "psi(n)");
    expect_relative(st.layer_order, ref.layer_order, 1e-12, "layer_order");
    EXPECT_EQ(st.layer_count, ref.layer_count);
  }
}

// (c) The ideal gas: g(r) of uniform random positions is 1 (up to (N - 1)/N). N = 4096 in L = 16 s, h = s:
// the shells 1 s <= r < 2 s hold about 1.2e5 ordered pairs (standard deviation 0.4 % of the mean g), each
// bin there about 3000 (2.6 %). A normalisation off by a factor 2 fails both bounds by far.
TYPED_TEST(Structure, IdealGasPairCorrelationIsOne) {
  const int n_side = 16, N = n_side * n_side * n_side;
  const double s = 1e-4, h = s, L = n_side * s;
  const sph::StructureSample st = sph::measure_structure<TypeParam>(random_positions(N, L, 2024), L, 0.29 * L, s, h);
  const double dr = st.r_max / st.bins;
  double weighted = 0.0, volume = 0.0;
  for (int b = 0; b < st.bins; ++b) {
    if (b * dr < h) continue;
    const double shell = std::pow(b + 1.0, 3) - std::pow(b, 3);
    weighted += st.g_r[b] * shell;
    volume += shell;
    EXPECT_NEAR(st.g_r[b], 1.0, 0.2) << "bin " << b;
  }
  EXPECT_NEAR(weighted / volume, 1.0, 0.05);
  // Disorder: Q6 and the layer order at the 1/sqrt level (random bonds: Q6 ~ sqrt(2 / N_bonds); random
  // phases: psi(n) ~ sqrt(pi / (4 N))), bounds 5 times that.
  EXPECT_LT(st.Q6_global, 5.0 * std::sqrt(2.0 / st.bonds));
  EXPECT_LT(st.layer_order, 5.0 / std::sqrt(static_cast<double>(N)));
}

// Positions given as images outside the box (across x with the Lees–Edwards shift, across y and z by whole
// box lengths) measure as the same state.
TYPED_TEST(Structure, PositionsOutsideTheBoxAreWrapped) {
  const double s = 1e-4, L = 8 * s, h = 1.1 * s, delta = 0.43 * L;
  const std::vector<double> inside = random_positions(512, L, 5);
  std::vector<double> outside = inside;
  std::mt19937_64 gen(6);
  std::uniform_int_distribution<int> image(-2, 2);
  for (std::size_t i = 0; i < outside.size(); i += 3) {
    const int a = image(gen), b = image(gen), c = image(gen);
    outside[i] += a * L;
    outside[i + 1] += b * L;
    outside[i + 2] += a * delta + c * L;
  }
  const sph::StructureSample in = sph::measure_structure<TypeParam>(inside, L, delta, s, h);
  const sph::StructureSample out = sph::measure_structure<TypeParam>(outside, L, delta + 3 * L, s, h);
  EXPECT_NEAR(out.offset, in.offset, 1e-15 * L);  // the offset is taken mod L
  EXPECT_EQ(out.pair_counts, in.pair_counts);
  EXPECT_EQ(out.bonds, in.bonds);
  expect_relative(out.q6_mean, in.q6_mean, 1e-12, "q6_mean");
  expect_relative(out.Q6_global, in.Q6_global, 1e-12, "Q6_global");
  expect_relative(out.layer_order, in.layer_order, 1e-12, "layer_order");
  EXPECT_EQ(out.layer_count, in.layer_count);
}

#ifdef SPHSHEAR_HAS_DEVICE_EMULATION
// The kernels on the emulated device (src/engine/device_emulation.hpp: the devices' LayoutLeft) equal those on the
// host, given the same positions in the box.
template <class Space>
sph::StructureSample on_space(const std::vector<double>& xs, const sph::LeesEdwardsBox& box, double s, double h) {
  using E = typename Space::execution_space;
  const int n = static_cast<int>(xs.size() / 3);
  sph::VectorView<Space> x("x", n);
  auto xh = Kokkos::create_mirror_view(x);
  for (int i = 0; i < n; ++i)
    for (int a = 0; a < 3; ++a) xh(i, a) = xs[3 * i + a];
  Kokkos::deep_copy(x, xh);
  return sph::compute_structure(E(), box, x, s, h);
}

TEST(StructureDevice, EmulatedDeviceEqualsHost) {
  const double s = 1e-4, L = 8 * s, h = 1.2 * s;
  const std::vector<double> xs = random_positions(512, L, 21);
  const sph::LeesEdwardsBox box{L, 0.58 * L, 0.0};
  const sph::StructureSample host = on_space<Kokkos::HostSpace>(xs, box, s, h);
  std::vector<sph::StructureSample> devices = {on_space<sph::EmulatedDeviceSpace>(xs, box, s, h)};
#ifdef KOKKOS_ENABLE_OPENMP
  devices.push_back(on_space<sph::EmulatedDeviceSpaceOpenMP>(xs, box, s, h));
#endif
  for (const sph::StructureSample& dev : devices) {
    EXPECT_EQ(dev.pair_counts, host.pair_counts);
    EXPECT_EQ(dev.bonds, host.bonds);
    expect_relative(dev.q6_mean, host.q6_mean, 1e-12, "q6_mean");
    expect_relative(dev.Q6_global, host.Q6_global, 1e-12, "Q6_global");
    for (std::size_t k = 0; k < host.layer_psi.size(); ++k)
      expect_relative(dev.layer_psi[k], host.layer_psi[k], 1e-12, "psi(n)");
    EXPECT_EQ(dev.layer_count, host.layer_count);
  }
}
#endif

TEST(StructureOptions, RejectsRangeBeyondHalfTheBoxAndBadInput) {
  const double s = 1e-4, L = 4 * s;
  const std::vector<double> xs = lattice(4, s);
  EXPECT_THROW(sph::measure_structure(xs, L, 0.0, s, 1.0 * s), std::invalid_argument);  // 2h = L/2
  EXPECT_NO_THROW(sph::measure_structure(xs, L, 0.0, s, 0.9 * s));
  sph::StructureOptions wide;
  wide.q6_cutoff = 2.0;
  EXPECT_THROW(sph::measure_structure(xs, L, 0.0, s, 0.9 * s, wide), std::invalid_argument);
  EXPECT_THROW(sph::measure_structure(std::vector<double>(4, 0.0), L, 0.0, s, 0.9 * s), std::invalid_argument);
  sph::StructureOptions no_bins;
  no_bins.bins = 0;
  EXPECT_THROW(sph::measure_structure(xs, L, 0.0, s, 0.9 * s, no_bins), std::invalid_argument);
}

}  // namespace
