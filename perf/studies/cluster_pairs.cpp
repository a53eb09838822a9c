// Study (not part of the build): would cluster pair loops beat the row loops of the density pass at this
// code's neighbour density? The density sum rho_i = sum_j W_ij over a half list, computed twice on the same
// perturbed lattice (spacing s = h = 1, support 2h, periodic cube, no shear):
//   rows:     one row per particle, its partners by index (a gather per entry), the form the engine uses;
//   clusters: particles grouped in clusters of C = 8 (2x2x2 lattice blocks) or 4 (1x2x2), the pairs of
//             clusters whose bounding boxes come within 2h + skin, with one image shift per cluster pair,
//             every lane pair computed (no gather within a cluster pair) and the ones beyond 2h adding 0.
// It prints the useful share of the lane pairs (pairs within 2h / lane pairs) and the time per pair.
// docs/performance.md quotes the figures.
//
//   g++ -O3 -march=native -fno-math-errno -fno-trapping-math -std=c++17 perf/studies/cluster_pairs.cpp -o cluster_pairs
//   taskset -c 0 ./cluster_pairs [M=10 lattice points per side (even)] [skin=0.1 in h] [C=8 or 4]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <vector>

namespace {
constexpr double inv_4pi = 0.079577471545947667884;
inline double positive_part(double x) { return 0.5 * (x + std::fabs(x)); }
inline double W(double q) {  // cubic spline, h = 1
  const double a = positive_part(2.0 - q), b = positive_part(1.0 - q);
  return inv_4pi * (a * a * a - 4.0 * b * b * b);
}
struct ClusterPair {
  int i, j;
  double sx, sy, sz;  // image shift added to the j cluster
};
}  // namespace

int main(int argc, char** argv) {
  const int M = argc > 1 ? std::atoi(argv[1]) : 10;
  const double skin = argc > 2 ? std::atof(argv[2]) : 0.1;
  const int C = argc > 3 ? std::atoi(argv[3]) : 8;
  if (M % 2 != 0 || (C != 8 && C != 4)) {
    std::fprintf(stderr, "M must be even and C 8 or 4\n");
    return 2;
  }
  const double L = M, cut = 2.0, range = cut + skin;
  if (L < 2.0 * range) {
    std::fprintf(stderr, "the box must be at least 2 (2h + skin) wide\n");
    return 2;
  }
  const int N = M * M * M, B = M / 2, BX = C == 8 ? B : M, NC = BX * B * B;
  // Particles in cluster order, perturbed by +-0.2 s in each coordinate.
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-0.2, 0.2);
  std::vector<double> x(3 * N), cx(N), cy(N), cz(N);
  for (int c = 0; c < NC; ++c) {
    const int bx = c / (B * B), by = (c / B) % B, bz = c % B;
    for (int q = 0; q < C; ++q) {
      const int i = C * c + q;
      x[3 * i] = (C == 8 ? 2 * bx + (q >> 2) : bx) + 0.5 + u(rng);
      x[3 * i + 1] = 2 * by + ((q >> 1) & 1) + 0.5 + u(rng);
      x[3 * i + 2] = 2 * bz + (q & 1) + 0.5 + u(rng);
      cx[i] = x[3 * i];
      cy[i] = x[3 * i + 1];
      cz[i] = x[3 * i + 2];
    }
  }
  const auto image = [&](double d) { return d - L * std::rint(d / L); };
  // The half list of the row loops: pairs i < j within 2h + skin.
  std::vector<std::vector<int>> rows(N);
  long entries = 0, exact = 0;
  for (int i = 0; i < N; ++i)
    for (int j = i + 1; j < N; ++j) {
      const double dx = image(x[3 * i] - x[3 * j]), dy = image(x[3 * i + 1] - x[3 * j + 1]),
                   dz = image(x[3 * i + 2] - x[3 * j + 2]), r2 = dx * dx + dy * dy + dz * dz;
      if (r2 < range * range) {
        rows[i].push_back(j);
        ++entries;
        exact += r2 < cut * cut ? 1 : 0;
      }
    }
  // Cluster bounding boxes and the cluster pairs (ci <= cj; ci == cj only without a shift).
  std::vector<double> lo(3 * NC, 1e300), hi(3 * NC, -1e300);
  for (int c = 0; c < NC; ++c)
    for (int q = 0; q < C; ++q)
      for (int a = 0; a < 3; ++a) {
        lo[3 * c + a] = std::min(lo[3 * c + a], x[3 * (C * c + q) + a]);
        hi[3 * c + a] = std::max(hi[3 * c + a], x[3 * (C * c + q) + a]);
      }
  std::vector<ClusterPair> pairs;
  for (int ci = 0; ci < NC; ++ci)
    for (int cj = ci; cj < NC; ++cj)
      for (int ix = -1; ix <= 1; ++ix)
        for (int iy = -1; iy <= 1; ++iy)
          for (int iz = -1; iz <= 1; ++iz) {
            if (ci == cj && (ix != 0 || iy != 0 || iz != 0)) continue;  // beyond range: L >= 2 range
            const double s[3] = {ix * L, iy * L, iz * L};
            double d2 = 0.0;
            for (int a = 0; a < 3; ++a) {
              const double gap = std::max({0.0, lo[3 * cj + a] + s[a] - hi[3 * ci + a], lo[3 * ci + a] - hi[3 * cj + a] - s[a]});
              d2 += gap * gap;
            }
            if (d2 < range * range) pairs.push_back({ci, cj, s[0], s[1], s[2]});
          }
  std::vector<double> rho_rows(N), rho_clusters(N);
  const int reps = 2000;
  const auto t0 = std::chrono::steady_clock::now();
  for (int rep = 0; rep < reps; ++rep) {
    std::fill(rho_rows.begin(), rho_rows.end(), 0.0);
    for (int i = 0; i < N; ++i) {
      const double xi = x[3 * i], yi = x[3 * i + 1], zi = x[3 * i + 2];
      const int* nb = rows[i].data();
      const int m = static_cast<int>(rows[i].size());
      double w[128];
      for (int q = 0; q < m; ++q) {
        const int j = nb[q];
        const double dx = image(xi - x[3 * j]), dy = image(yi - x[3 * j + 1]), dz = image(zi - x[3 * j + 2]);
        w[q] = W(std::sqrt(dx * dx + dy * dy + dz * dz));
      }
      double sum = 0.0;
      for (int q = 0; q < m; ++q) {
        sum += w[q];
        rho_rows[nb[q]] += w[q];
      }
      rho_rows[i] += sum;
    }
  }
  const auto t1 = std::chrono::steady_clock::now();
  for (int rep = 0; rep < reps; ++rep) {
    std::fill(rho_clusters.begin(), rho_clusters.end(), 0.0);
    for (const ClusterPair& p : pairs) {
      const bool self = p.i == p.j;
      if (C == 8) {
        const double* xi = &cx[8 * p.i];
        const double* yi = &cy[8 * p.i];
        const double* zi = &cz[8 * p.i];
        double xj[8], yj[8], zj[8], sum_j[8] = {0, 0, 0, 0, 0, 0, 0, 0};
        for (int q = 0; q < 8; ++q) {
          xj[q] = cx[8 * p.j + q] + p.sx;
          yj[q] = cy[8 * p.j + q] + p.sy;
          zj[q] = cz[8 * p.j + q] + p.sz;
        }
        for (int a = 0; a < 8; ++a) {
          double w[8];
          for (int q = 0; q < 8; ++q) {
            const double dx = xi[a] - xj[q], dy = yi[a] - yj[q], dz = zi[a] - zj[q];
            const double wq = W(std::sqrt(dx * dx + dy * dy + dz * dz));
            w[q] = self && q <= a ? 0.0 : wq;  // within a cluster each pair once
            sum_j[q] += w[q];
          }
          double s = 0.0;
          for (int q = 0; q < 8; ++q) s += w[q];
          rho_clusters[8 * p.i + a] += s;
        }
        for (int q = 0; q < 8; ++q) rho_clusters[8 * p.j + q] += sum_j[q];
      } else {
        double w[16];
        for (int l = 0; l < 16; ++l) {
          const int a = 4 * p.i + l / 4, q = 4 * p.j + l % 4;
          const double dx = cx[a] - cx[q] - p.sx, dy = cy[a] - cy[q] - p.sy, dz = cz[a] - cz[q] - p.sz;
          const double wl = W(std::sqrt(dx * dx + dy * dy + dz * dz));
          w[l] = self && l % 4 <= l / 4 ? 0.0 : wl;
        }
        for (int a = 0; a < 4; ++a) rho_clusters[4 * p.i + a] += (w[4 * a] + w[4 * a + 1]) + (w[4 * a + 2] + w[4 * a + 3]);
        for (int q = 0; q < 4; ++q) rho_clusters[4 * p.j + q] += (w[q] + w[4 + q]) + (w[8 + q] + w[12 + q]);
      }
    }
  }
  const auto t2 = std::chrono::steady_clock::now();
  double diff = 0.0;
  for (int i = 0; i < N; ++i) diff = std::max(diff, std::fabs(rho_rows[i] - rho_clusters[i]) / rho_rows[i]);
  const double us_rows = std::chrono::duration<double, std::micro>(t1 - t0).count() / reps;
  const double us_clusters = std::chrono::duration<double, std::micro>(t2 - t1).count() / reps;
  const double lanes = static_cast<double>(C) * C * pairs.size();
  std::printf("N = %d, skin %.2f h, clusters of %d: row list %ld entries (%.0f %% within 2h), %zu cluster pairs = %.0f lane pairs (%.0f %% within 2h)\n",
              N, skin, C, entries, 100.0 * exact / entries, pairs.size(), lanes, 100.0 * exact / lanes);
  std::printf("rows %.1f us (%.2f ns per entry), clusters %.1f us (%.2f ns per lane pair); largest relative difference %.1e\n",
              us_rows, 1e3 * us_rows / entries, us_clusters, 1e3 * us_clusters / lanes, diff);
  return diff < 1e-12 ? 0 : 1;
}
