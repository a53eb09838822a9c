// The cell list with Lees–Edwards windows against a brute-force O(N^2) minimum image: same neighbour sets,
// same pair vectors and velocity differences (with the jump), for random positions, particles on cell faces,
// and offsets 0, just below a cell width, 0.37 L and just below L. The exact list that the density pass
// filters from a stored list, with its kept pair geometry, against the same brute force.
#include <algorithm>
#include <cmath>
#include <random>
#include <type_traits>
#include <vector>

#include <gtest/gtest.h>

#include "backends.hpp"
#include "cell_list.hpp"
#include "cubic_spline.hpp"
#include "density.hpp"
#include "forces.hpp"
#include "integrate.hpp"
#include "pair_geometry.hpp"
#include "step_launch.hpp"

namespace {

template <class E>
class Neighbors : public ::testing::Test {};
TYPED_TEST_SUITE(Neighbors, sph::test::Backends, sph::test::BackendName);

struct Pair {
  int j;
  double d[3], dv[3];
};

// Brute force: every j != i, nearest image by explicit search over image shifts (independent of the
// rint-based minimum image of the kernels): image (kx, ky, kz) of j sits at
// x_j + kx L, y_j + ky L, z_j + kx delta + kz L and moves with v_j + kx jump e_z.
std::vector<std::vector<Pair>> brute_force(const std::vector<double>& x, const std::vector<double>& v, double L,
                                           double delta, double jump, double cutoff) {
  const int n = static_cast<int>(x.size() / 3);
  std::vector<std::vector<Pair>> out(n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      if (j == i) continue;
      for (int kx = -1; kx <= 1; ++kx)
        for (int ky = -1; ky <= 1; ++ky)
          for (int kz = -2; kz <= 2; ++kz) {
            const double d[3] = {x[3 * i] - (x[3 * j] + kx * L), x[3 * i + 1] - (x[3 * j + 1] + ky * L),
                                 x[3 * i + 2] - (x[3 * j + 2] + kx * delta + kz * L)};
            const double r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
            if (r2 < cutoff * cutoff) {
              Pair p{j, {d[0], d[1], d[2]},
                     {v[3 * i] - v[3 * j], v[3 * i + 1] - v[3 * j + 1], v[3 * i + 2] - (v[3 * j + 2] + kx * jump)}};
              out[i].push_back(p);
            }
          }
    }
  for (auto& list : out) std::sort(list.begin(), list.end(), [](const Pair& a, const Pair& b) { return a.j < b.j; });
  return out;
}

// The pairs of the cell list's neighbour list, each row sorted by j. A half list (each pair once, in one of
// its two rows: the stencil's half shell) is unfolded: (i, j) also goes into row j as (j, i), with -d and -dv.
// With row blocks (MemberData::blocks) a pair of two blocks is held in both rows and is not unfolded; the
// rows' padding is checked too.
template <class E>
std::vector<std::vector<Pair>> cell_list_pairs(const std::vector<double>& x, const std::vector<double>& v, double L,
                                               double delta, double jump, double cutoff, int* nc_out,
                                               const bool half = false, const int blocks = 1) {
  using M = typename E::memory_space;
  const int n = static_cast<int>(x.size() / 3);
  sph::VectorView<M> xd("x", n);
  auto xh = Kokkos::create_mirror_view(xd);
  for (int i = 0; i < n; ++i)
    for (int a = 0; a < 3; ++a) xh(i, a) = x[3 * i + a];
  Kokkos::deep_copy(xd, xh);
  const sph::LeesEdwardsBox box{L, delta, jump};
  sph::CellList<M> cells;
  sph::NeighborList<M> list;
  list.half = half;
  E exec;
  sph::build_cell_list(exec, L, cutoff, xd, cells);
  if (blocks == 1) {
    sph::build_neighbor_list(exec, box, cutoff, xd, cells, list);
  } else {
    sph::MemberData m = sph::member_geometry(box, cutoff);
    m.blocks = blocks;
    sph::VectorView<M> x_ref("x_ref", n);
    sph::build_neighbor_list<sph::LeesEdwardsBox>(exec, sph::single_member_batch<M>(m, n), xd, cells, list, x_ref);
  }
  exec.fence();
  *nc_out = cells.nc;
  auto counts = Kokkos::create_mirror_view_and_copy(Kokkos::HostSpace(), list.counts);
  auto nb = Kokkos::create_mirror_view_and_copy(Kokkos::HostSpace(), list.neighbors);
  EXPECT_EQ(list.capacity % sph::kRowPad, 0);
  std::vector<std::vector<Pair>> out(n);
  for (int i = 0; i < n; ++i) {
    const sph::RowRange block = sph::block_range_of(i, 0, n, half ? blocks : 1);
    for (int p = 0; p < counts(i); ++p) {
      const int j = nb(i, p);
      Pair q{j, {x[3 * i] - x[3 * j], x[3 * i + 1] - x[3 * j + 1], x[3 * i + 2] - x[3 * j + 2]},
             {v[3 * i] - v[3 * j], v[3 * i + 1] - v[3 * j + 1], v[3 * i + 2] - v[3 * j + 2]}};
      box.minimum_image(q.d, q.dv);
      out[i].push_back(q);
      if (half && block.contains(j)) out[j].push_back(Pair{i, {-q.d[0], -q.d[1], -q.d[2]}, {-q.dv[0], -q.dv[1], -q.dv[2]}});
    }
    for (int p = counts(i); counts(i) > 0 && p < list.capacity && p % sph::kRowPad != 0; ++p)
      EXPECT_EQ(nb(i, p), nb(i, counts(i) - 1)) << "padding of row " << i;
  }
  for (auto& row : out) std::sort(row.begin(), row.end(), [](const Pair& a, const Pair& b) { return a.j < b.j; });
  return out;
}

void expect_same(const std::vector<std::vector<Pair>>& a, const std::vector<std::vector<Pair>>& b, double L,
                 const char* what) {
  ASSERT_EQ(a.size(), b.size());
  long pairs = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    ASSERT_EQ(a[i].size(), b[i].size()) << what << ": particle " << i;
    for (std::size_t k = 0; k < a[i].size(); ++k) {
      ASSERT_EQ(a[i][k].j, b[i][k].j) << what << ": particle " << i;
      for (int c = 0; c < 3; ++c) {
        ASSERT_NEAR(a[i][k].d[c], b[i][k].d[c], 1e-12 * L) << what << ": pair " << i << "," << a[i][k].j;
        ASSERT_NEAR(a[i][k].dv[c], b[i][k].dv[c], 1e-12) << what << ": pair " << i << "," << a[i][k].j;
      }
    }
    pairs += static_cast<long>(a[i].size());
  }
  EXPECT_GT(pairs, 0) << what;
}

TYPED_TEST(Neighbors, CellListEqualsBruteForceLeesEdwards) {
  std::mt19937_64 gen(12345);
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  struct Case {
    double L, cutoff;
    int n, nc;  // particles, cells per side expected
  };
  // Cells of at least half the cutoff (cell_grid): nc = 10 (the paper's cell: L = 10 s, cutoff 2 s), nc = 6
  // with cell width above cutoff / 2, nc = 8, nc = 14, nc = 5 (the smallest grid: the shifted z window of
  // 6 cells sees one cell through two images), and a box too small for cells (brute-force path).
  for (const Case c : {Case{10.0, 2.0, 600, 10}, Case{6.3, 2.0, 300, 6}, Case{8.0, 2.0, 400, 8},
                       Case{15.0, 2.1, 900, 14}, Case{5.0, 2.0, 200, 5}, Case{4.9, 2.0, 200, 1}}) {
    const double w = c.L / sph::cell_grid(c.L, c.cutoff).nc;
    for (double delta : {0.0, w * (1.0 - 1e-12), 0.37 * c.L, c.L * (1.0 - 1e-12)}) {
      std::vector<double> x(3 * c.n), v(3 * c.n);
      for (double& xa : x) xa = c.L * u(gen);
      for (double& va : v) va = u(gen);
      // Some particles exactly on cell faces and on the box faces.
      for (int k = 0; k < c.n / 10; ++k) {
        const int a = k % 3;
        x[3 * k + a] = -0.5 * c.L + w * (k % std::max(1, static_cast<int>(c.L / w)));
      }
      const double jump = 2.5;
      int nc = 0;
      const auto cells = cell_list_pairs<TypeParam>(x, v, c.L, delta, jump, c.cutoff, &nc);
      const auto brute = brute_force(x, v, c.L, delta, jump, c.cutoff);
      SCOPED_TRACE(::testing::Message() << "L = " << c.L << ", nc = " << nc << ", delta = " << delta);
      EXPECT_EQ(nc, c.nc);
      expect_same(cells, brute, c.L, "Lees-Edwards");
      // The half list, unfolded: every pair exactly once (a pair held twice or missed changes a row's size).
      int nc_half = 0;
      expect_same(cell_list_pairs<TypeParam>(x, v, c.L, delta, jump, c.cutoff, &nc_half, true), brute, c.L,
                  "Lees-Edwards, half list");
      // With row blocks (host backends): a pair within a block once, a pair of two blocks in both rows;
      // unfolded as such, the same pairs again (a pair of two blocks missing its mirror, or a pair within
      // a block held twice, changes a row's size).
      if (std::is_same<typename TypeParam::memory_space, Kokkos::HostSpace>::value)
        for (const int blocks : {2, 3, 7}) {
          SCOPED_TRACE(::testing::Message() << blocks << " row blocks");
          expect_same(cell_list_pairs<TypeParam>(x, v, c.L, delta, jump, c.cutoff, &nc_half, true, blocks), brute,
                      c.L, "Lees-Edwards, half list with row blocks");
        }
    }
  }
}

TYPED_TEST(Neighbors, DeterministicOrder) {
  // Two builds of the same state give identical lists in identical order.
  std::mt19937_64 gen(7);
  std::uniform_real_distribution<double> u(-5.0, 5.0);
  std::vector<double> x(3000), v(3000, 0.0);
  for (double& xa : x) xa = u(gen);
  int nc = 0;
  const auto a = cell_list_pairs<TypeParam>(x, v, 10.0, 0.4, 1.0, 2.0, &nc);
  const auto b = cell_list_pairs<TypeParam>(x, v, 10.0, 0.4, 1.0, 2.0, &nc);
  EXPECT_EQ(nc, 10);
  for (std::size_t i = 0; i < a.size(); ++i) {
    ASSERT_EQ(a[i].size(), b[i].size());
    for (std::size_t k = 0; k < a[i].size(); ++k) ASSERT_EQ(a[i][k].j, b[i][k].j);
  }
}

template <class View>
std::vector<typename View::non_const_value_type> to_host(const View& v) {
  auto h = Kokkos::create_mirror_view_and_copy(Kokkos::HostSpace(), v);
  return std::vector<typename View::non_const_value_type>(h.data(), h.data() + h.extent(0));
}

// The one pass of filter_and_density (kernels/density.hpp) over a stored list of range 2.3h: the exact list
// it filters, the pair geometry it keeps and the densities it sums, against the brute force; the force
// launch gives the same bits from the kept geometry as from recomputed pair vectors; and a pass that has to
// grow the exact list (capacity 2 to start with) gives the same bits as one that does not.
// 700 random particles in a Lees–Edwards cell (offset 0.37 L) with random velocities, their cell list and
// stored list of range 2.3h (full or half).
template <class E>
struct RandomCell {
  using M = typename E::memory_space;
  using Box = sph::LeesEdwardsBox;
  static constexpr int n = 700;
  static constexpr double L = 10.0, h = 1.0, range = 2.3 * h, delta = 0.37 * L, jump = 2.5;
  std::vector<double> x, v;
  sph::SPHParams params;
  Box box{L, delta, jump};
  sph::MemberData md;
  sph::Batch<M> batch;
  sph::Fields<M> f = sph::make_fields<M>(n);
  E exec;
  sph::CellList<M> cells;
  sph::NeighborList<M> stored;

  RandomCell(const bool half, const unsigned seed, const int blocks = 1) : x(3 * n), v(3 * n) {
    std::mt19937_64 gen(seed);
    std::uniform_real_distribution<double> u(-0.5, 0.5);
    for (double& xa : x) xa = L * u(gen);
    for (double& va : v) va = u(gen);
    params.mass = 1.0;
    params.h = h;
    params.eta0 = 0.3;
    params.xi = 5.0;
    params.epsilon = 0.01;
    params.eos = sph::TaitEOS{0.7, 2.0, 7.0};
    md = sph::member_geometry(box, range);
    md.params = params;
    md.blocks = blocks;
    batch = sph::single_member_batch<M>(md, n);
    auto xh = Kokkos::create_mirror_view(f.x);
    auto vh = Kokkos::create_mirror_view(f.v);
    for (int i = 0; i < n; ++i)
      for (int a = 0; a < 3; ++a) {
        xh(i, a) = x[3 * i + a];
        vh(i, a) = v[3 * i + a];
      }
    Kokkos::deep_copy(f.x, xh);
    Kokkos::deep_copy(f.v, vh);
    stored.half = half;
    sph::build_cell_list(exec, batch, 1, sph::cell_grid(L, range), f.x, cells);
    sph::build_neighbor_list<Box>(exec, batch, f.x, cells, stored, f.x_ref);
  }
};

template <class E>
void expect_exact_list_with_geometry(const bool half) {
  using M = typename E::memory_space;
  using Box = sph::LeesEdwardsBox;
  RandomCell<E> c(half, half ? 99 : 98);
  constexpr int n = RandomCell<E>::n;
  constexpr double L = RandomCell<E>::L, h = RandomCell<E>::h, delta = RandomCell<E>::delta, jump = RandomCell<E>::jump;
  const std::vector<double>& x = c.x;
  const std::vector<double>& v = c.v;
  const sph::SPHParams& params = c.params;
  const sph::Batch<M>& batch = c.batch;
  sph::Fields<M>& f = c.f;
  E& exec = c.exec;
  sph::NeighborList<M>& stored = c.stored;
  sph::NeighborList<M> exact;
  const sph::PairScatter<E> density_scatter = half ? sph::PairScatter<E>(exec, n, "d") : sph::PairScatter<E>();
  const sph::PairScatter<E> force_scatter = half ? sph::PairScatter<E>(exec, 3 * n, "f") : sph::PairScatter<E>();
  exact.keep_geometry = true;
  sph::filter_and_density<Box>(exec, batch, f, stored, exact, false, density_scatter);
  exec.fence();
  ASSERT_TRUE(exact.has_geometry());
  EXPECT_EQ(exact.half, half);

  // Both lists pad each row to the next multiple of kRowPad with its last partner (pad_row), within a capacity
  // that is a multiple of kRowPad: the host's pair loops read those entries as whole vectors.
  for (const sph::NeighborList<M>* list : {&stored, &exact}) {
    ASSERT_EQ(list->capacity % sph::kRowPad, 0);
    ASSERT_EQ(static_cast<int>(list->neighbors.extent(1)), list->capacity);
    auto cnt = Kokkos::create_mirror_view_and_copy(Kokkos::HostSpace(), list->counts);
    auto row = Kokkos::create_mirror_view_and_copy(Kokkos::HostSpace(), list->neighbors);
    long padded = 0;
    for (int i = 0; i < n; ++i) {
      ASSERT_LE(cnt(i), list->capacity);
      for (int q = cnt(i); q < list->capacity && q % sph::kRowPad != 0 && cnt(i) > 0; ++q, ++padded)
        ASSERT_EQ(row(i, q), row(i, cnt(i) - 1)) << "row " << i << ", entry " << q << " of " << cnt(i);
    }
    EXPECT_GT(padded, n);
  }

  // Exact list and geometry against the brute force within 2h.
  const auto brute = brute_force(x, v, L, delta, jump, params.cutoff());
  auto counts = Kokkos::create_mirror_view_and_copy(Kokkos::HostSpace(), exact.counts);
  auto nb = Kokkos::create_mirror_view_and_copy(Kokkos::HostSpace(), exact.neighbors);
  auto geo = Kokkos::create_mirror_view_and_copy(Kokkos::HostSpace(), exact.geometry);
  std::vector<std::vector<int>> sets(n);
  long entries = 0;
  for (int i = 0; i < n; ++i)
    for (int q = 0; q < counts(i); ++q) {
      const int j = nb(i, q);
      sets[i].push_back(j);
      if (half) sets[j].push_back(i);
      ++entries;
      const auto it = std::find_if(brute[i].begin(), brute[i].end(), [&](const Pair& p) { return p.j == j; });
      ASSERT_NE(it, brute[i].end()) << "pair " << i << "," << j << " is not within 2h";
      for (int a = 0; a < 3; ++a) ASSERT_NEAR(geo(i, a, q), it->d[a], 1e-12 * L) << "pair " << i << "," << j;
      EXPECT_EQ(geo(i, 3, q), std::sqrt(geo(i, 0, q) * geo(i, 0, q) + geo(i, 1, q) * geo(i, 1, q) + geo(i, 2, q) * geo(i, 2, q)));
      // The velocity shift of the image: v_i - v_j + shift = v_ij.
      ASSERT_NEAR(v[3 * i + 2] - v[3 * j + 2] + geo(i, 4, q), it->dv[2], 1e-12) << "pair " << i << "," << j;
    }
  EXPECT_GT(entries, 10 * n / (half ? 2 : 1));
  if (half) {
    // Each row holds about half of its neighbours wherever it sits in the index order (the stencil's half
    // shell): the first and the second half of the rows hold about the same number of pairs (with the rule
    // j > i these random positions would give them 3/4 and 1/4).
    long first = 0, second = 0;
    for (int i = 0; i < n; ++i) (2 * i < n ? first : second) += counts(i);
    EXPECT_NEAR(static_cast<double>(first) / (first + second), 0.5, 0.05) << first << " against " << second;
  }
  for (int i = 0; i < n; ++i) {
    std::sort(sets[i].begin(), sets[i].end());
    ASSERT_EQ(sets[i].size(), brute[i].size()) << "particle " << i;
    for (std::size_t k = 0; k < sets[i].size(); ++k) ASSERT_EQ(sets[i][k], brute[i][k].j) << "particle " << i;
  }

  // Densities against the brute-force sum m (W(0) + sum_j W_ij).
  const std::vector<double> rho = to_host(f.rho);
  for (int i = 0; i < n; ++i) {
    double sum = sph::CubicSpline::W(0.0, h);
    for (const Pair& p : brute[i]) sum += sph::CubicSpline::W(std::sqrt(p.d[0] * p.d[0] + p.d[1] * p.d[1] + p.d[2] * p.d[2]), h);
    ASSERT_NEAR(rho[i], params.mass * sum, 1e-13 * rho[i]) << "particle " << i;
  }

  // Forces from the kept geometry and recomputed: the same bits.
  sph::compute_accelerations<Box>(exec, batch, f, f.v, exact, false, force_scatter);
  exec.fence();
  auto a_kept = Kokkos::create_mirror_view_and_copy(Kokkos::HostSpace(), f.a);
  sph::NeighborList<M> recompute = exact;
  recompute.keep_geometry = false;
  ASSERT_FALSE(recompute.has_geometry());
  sph::compute_accelerations<Box>(exec, batch, f, f.v, recompute, false, force_scatter);
  exec.fence();
  auto a_new = Kokkos::create_mirror_view_and_copy(Kokkos::HostSpace(), f.a);
  double largest = 0.0;
  for (int i = 0; i < n; ++i)
    for (int a = 0; a < 3; ++a) {
      ASSERT_EQ(a_kept(i, a), a_new(i, a)) << "particle " << i << ", component " << a;
      largest = std::max(largest, std::fabs(a_kept(i, a)));
    }
  EXPECT_GT(largest, 0.0);

  // A pass that overflows the exact list (capacity 2) grows it, runs again and gives the same bits.
  sph::Fields<M> g = sph::make_fields<M>(n);
  Kokkos::deep_copy(g.x, f.x);
  sph::NeighborList<M> small;
  small.keep_geometry = true;
  sph::detail::reserve_rows(exec, small, n, 2);
  sph::filter_and_density<Box>(exec, batch, g, stored, small, false, density_scatter);
  exec.fence();
  EXPECT_GT(small.capacity, 2);
  const std::vector<double> rho_small = to_host(g.rho);
  const std::vector<int> counts_small = to_host(small.counts);
  for (int i = 0; i < n; ++i) {
    ASSERT_EQ(rho_small[i], rho[i]) << "particle " << i;
    ASSERT_EQ(counts_small[i], counts(i)) << "particle " << i;
  }
}

TYPED_TEST(Neighbors, ExactListKeepsPairGeometryFullList) { expect_exact_list_with_geometry<TypeParam>(false); }
TYPED_TEST(Neighbors, ExactListKeepsPairGeometryHalfList) { expect_exact_list_with_geometry<TypeParam>(true); }

// The host's two-pass rows (kernels/row_chunks.hpp: the pair terms of a chunk in a vectorised loop, then the
// sums and the scatter) against the single loop that GPUs and baseline builds run: the same bits for every
// row sum, every scattered share and every kept pair-geometry entry, for the density and for the forces
// (from kept and from recomputed geometry). Rows are taken in order on the host, so the scatter's order is
// the same in both.
template <class E, class Model>
void expect_two_pass_rows_equal_single_loop(const bool half) {
  using M = typename E::memory_space;
  using Box = sph::LeesEdwardsBox;
  RandomCell<E> c(half, half ? 41 : 40);
  constexpr int n = RandomCell<E>::n;
  sph::NeighborList<M> pairs;
  pairs.keep_geometry = true;
  const sph::PairScatter<E> scatter = half ? sph::PairScatter<E>(c.exec, n, "d") : sph::PairScatter<E>();
  sph::filter_and_density<Box, typename Model::Kernel>(c.exec, c.batch, c.f, c.stored, pairs, true, scatter);
  c.exec.fence();
  ASSERT_TRUE(pairs.has_geometry());
  const sph::RowRange all{0, n};  // one row block: every partner gets its share
  using Kernel = typename Model::Kernel;
  // Density rows with the geometry stored into two separate lists.
  sph::NeighborList<M> list[2] = {pairs, pairs};
  std::vector<double> sums[2], shares[2];
  for (int pass = 0; pass < 2; ++pass) {
    list[pass].geometry = sph::RowGeometryView<M>("geometry", n, 5, pairs.capacity);
    shares[pass].assign(n, 0.0);
    const sph::ScatterRow<false> out{shares[pass].data()};
    const sph::DensityPass<Kernel, Box, M, sph::KeepGeometry> density{c.f, list[pass], {c.f.x}, false};
    for (int g = 0; g < n; ++g)
      sums[pass].push_back(
          pass == 0 ? density.template row<sph::HalfList, sph::BlockTest, sph::EntryLoop>(c.md, c.box, density.reads(), g, all, out)
                    : density.template row<sph::HalfList, sph::BlockTest, sph::ChunkLoop>(c.md, c.box, density.reads(), g, all, out));
  }
  long entries = 0;
  for (int g = 0; g < n; ++g) {
    ASSERT_EQ(sums[0][g], sums[1][g]) << "density row " << g;
    ASSERT_EQ(shares[0][g], shares[1][g]) << "density share of " << g;
    for (int q = 0; q < pairs.count(g); ++q, ++entries)
      for (int a = 0; a < 5; ++a) ASSERT_EQ(list[0].geometry(g, a, q), list[1].geometry(g, a, q)) << g << " " << q << " " << a;
  }
  EXPECT_GT(entries, 10 * n / (half ? 2 : 1));
  EXPECT_GT(*std::max_element(sums[0].begin(), sums[0].end()), 0.0);
  // Force rows, from the kept geometry and recomputed, with the predicted velocities.
  auto force_rows = [&](auto geometry) {
    using Pass = sph::ForcePass<Model, Box, M, decltype(geometry)>;
    const Pass forces{c.f, pairs, {c.f.x, c.f.v_pred, c.f.p_over_rho2, c.f.inv_rho}, false};
    std::vector<sph::ForceSum> rows[2];
    std::vector<double> fshares[2];
    for (int pass = 0; pass < 2; ++pass) {
      fshares[pass].assign(3 * n, 0.0);
      const sph::ScatterRow<false> out{fshares[pass].data()};
      for (int g = 0; g < n; ++g)
        rows[pass].push_back(
            pass == 0 ? forces.template row<sph::HalfList, sph::BlockTest, sph::EntryLoop>(c.md, c.box, forces.reads(), g, all, out)
                      : forces.template row<sph::HalfList, sph::BlockTest, sph::ChunkLoop>(c.md, c.box, forces.reads(), g, all, out));
    }
    double largest = 0.0;
    for (int g = 0; g < n; ++g) {
      ASSERT_EQ(rows[0][g].x, rows[1][g].x) << "force row " << g;
      ASSERT_EQ(rows[0][g].y, rows[1][g].y) << "force row " << g;
      ASSERT_EQ(rows[0][g].z, rows[1][g].z) << "force row " << g;
      for (int a = 0; a < 3; ++a) ASSERT_EQ(fshares[0][3 * g + a], fshares[1][3 * g + a]) << "force share of " << g;
      largest = std::max(largest, std::fabs(rows[0][g].x));
    }
    EXPECT_GT(largest, 0.0);
  };
  {
    SCOPED_TRACE("kept geometry");
    force_rows(sph::ReadGeometry{});
  }
  {
    SCOPED_TRACE("recomputed geometry");
    force_rows(sph::ComputeGeometry{});
  }
}

// The two-pass form exists for host memory only (rows with the entry index contiguous); the rows are run
// from host code here, so GPU backends skip the test.
template <class E>
void two_pass_rows_test(const bool half) {
  if constexpr (std::is_same<typename E::memory_space, Kokkos::HostSpace>::value) {
    // Every kernel function and viscosity model of the registry (kernels/pair_model.hpp).
    {
      SCOPED_TRACE("cubic spline, Cleary");
      expect_two_pass_rows_equal_single_loop<E, sph::PairModel<sph::CubicSpline, sph::ClearyViscosity>>(half);
    }
    {
      SCOPED_TRACE("Wendland C2, Cleary");
      expect_two_pass_rows_equal_single_loop<E, sph::PairModel<sph::WendlandC2, sph::ClearyViscosity>>(half);
    }
    {
      SCOPED_TRACE("cubic spline, Morris");
      expect_two_pass_rows_equal_single_loop<E, sph::PairModel<sph::CubicSpline, sph::MorrisViscosity>>(half);
    }
    {
      SCOPED_TRACE("Wendland C2, Morris");
      expect_two_pass_rows_equal_single_loop<E, sph::PairModel<sph::WendlandC2, sph::MorrisViscosity>>(half);
    }
  } else
    GTEST_SKIP() << "the two-pass pair rows are a host code path";
}

TYPED_TEST(Neighbors, TwoPassRowsEqualSingleLoopFullList) { two_pass_rows_test<TypeParam>(false); }
TYPED_TEST(Neighbors, TwoPassRowsEqualSingleLoopHalfList) { two_pass_rows_test<TypeParam>(true); }

// The half-list launches with a member per work item (PairScatter::member_items) against the launches by
// rows and the reading launches: densities, pressures, the kept pair geometry and the accelerations with
// the kick. On one thread the rows run in the same order in both, so the results are the same bits; on more
// threads the rows' sums are split among the threads' copies, which changes the grouping of the additions
// (round-off only). GPU backends scatter atomically and never use member items: both runs take the rows.
// With row blocks (MemberData::blocks) the rows skip the scatter of a pair of two blocks, which the
// partner's row holds too, and the work items are the blocks: the same again.
template <class E>
void expect_member_items_equal_rows(const int blocks = 1) {
  using M = typename E::memory_space;
  using Box = sph::LeesEdwardsBox;
  constexpr int n = RandomCell<E>::n;
  std::vector<double> rho[2], p[2], a[2], v[2], geometry[2];
  for (int form = 0; form < 2; ++form) {
    RandomCell<E> c(true, 43, blocks);
    sph::PairScatter<E> density_scatter(c.exec, n, "d"), force_scatter(c.exec, 3 * n, "f");
    const auto items = form == 0 ? sph::PairScatter<E>::Items::Rows : sph::PairScatter<E>::Items::Members;
    density_scatter.items = force_scatter.items = items;
    const bool host = std::is_same<M, Kokkos::HostSpace>::value;
    EXPECT_EQ(density_scatter.member_items(c.exec, 1), host && form == 1);
    sph::NeighborList<M> pairs;
    pairs.keep_geometry = true;
    c.md.dt = 1.0e-3;
    c.batch = sph::single_member_batch<M>(c.md, n);
    sph::filter_and_density<Box>(c.exec, c.batch, c.f, c.stored, pairs, true, density_scatter);
    sph::compute_accelerations<Box>(c.exec, c.batch, c.f, c.f.v_pred, pairs, true, force_scatter);
    c.exec.fence();
    ASSERT_TRUE(pairs.has_geometry());
    auto to_vector = [](const auto& view) {
      auto h = Kokkos::create_mirror_view_and_copy(Kokkos::HostSpace(), view);
      return std::vector<double>(h.data(), h.data() + h.size());
    };
    rho[form] = to_vector(c.f.rho);
    p[form] = to_vector(c.f.p);
    a[form] = to_vector(c.f.a);
    v[form] = to_vector(c.f.v);
    // The kept pair geometry of the entries in use (the rest of each row is not initialised).
    auto geometry_host = Kokkos::create_mirror_view_and_copy(Kokkos::HostSpace(), pairs.geometry);
    auto counts = Kokkos::create_mirror_view_and_copy(Kokkos::HostSpace(), pairs.counts);
    for (int g = 0; g < n; ++g)
      for (int c = 0; c < 5; ++c)
        for (int q = 0; q < counts(g); ++q) geometry[form].push_back(geometry_host(g, c, q));
    // The scatters are zero again after use.
    const std::vector<double> left_d = to_vector(density_scatter.copies), left_f = to_vector(force_scatter.copies);
    EXPECT_EQ(*std::max_element(left_d.begin(), left_d.end()), 0.0);
    EXPECT_EQ(*std::min_element(left_f.begin(), left_f.end()), 0.0);
    EXPECT_EQ(*std::max_element(left_f.begin(), left_f.end()), 0.0);
  }
  const bool exact = E().concurrency() == 1;
  double a_scale = 0.0;
  for (double x : a[0]) a_scale = std::max(a_scale, std::fabs(x));
  ASSERT_GT(a_scale, 0.0);
  ASSERT_GT(geometry[0].size(), 5u * 8u * n);
  ASSERT_EQ(geometry[0], geometry[1]);  // the same positions: the pair geometry is the same bits either way
  for (int g = 0; g < n; ++g) {
    EXPECT_NEAR(rho[1][g], rho[0][g], exact ? 0.0 : 1e-14 * rho[0][g]) << g;
    EXPECT_NEAR(p[1][g], p[0][g], exact ? 0.0 : 1e-12 * std::fabs(p[0][g]) + 1e-14) << g;
    for (int c = 0; c < 3; ++c) {
      EXPECT_NEAR(a[1][3 * g + c], a[0][3 * g + c], exact ? 0.0 : 1e-12 * a_scale) << g;
      EXPECT_NEAR(v[1][3 * g + c], v[0][3 * g + c], exact ? 0.0 : 1e-12 * a_scale * 1e-3 + 1e-15) << g;
    }
  }
}

TYPED_TEST(Neighbors, MemberItemsEqualRowsHalfList) { expect_member_items_equal_rows<TypeParam>(); }
TYPED_TEST(Neighbors, MemberItemsEqualRowsHalfListRowBlocks) {
  if (!std::is_same<typename TypeParam::memory_space, Kokkos::HostSpace>::value)
    GTEST_SKIP() << "row blocks are a host code path";
  expect_member_items_equal_rows<TypeParam>(3);
}

// The step in one launch (kernels/step_launch.hpp, host backends) against a launch per phase from the same
// state: kick_drift_and_displacement, the lists when due, the density with the predictor, the forces with
// the kick. Four cases: nothing due; the pair list due (a particle moved 0.15h since the filter); the stored
// list due (0.2h since the build: the launch stops after the kick, and the host rebuilds and runs the rest);
// a filtered row longer than the pair list's capacity (the pairs were filtered within h, now within 2.1h:
// the launch stops after the filter, and the host filters again with room). Both forms must give the same
// bits, the same lists and the same displacements, and a stopped launch must leave the densities alone.
template <class E>
void expect_step_launch_equals_phases(const int blocks) {
  using M = typename E::memory_space;
  using Box = sph::LeesEdwardsBox;
  using Scatter = sph::PairScatter<E>;
  constexpr int n = RandomCell<E>::n;
  enum Due { kNothing, kPairs, kStored, kRowTooLong };
  auto to_vector = [](const auto& view) {
    auto h = Kokkos::create_mirror_view_and_copy(Kokkos::HostSpace(), view);
    return std::vector<double>(h.data(), h.data() + h.size());
  };
  for (const Due due : {kNothing, kPairs, kStored, kRowTooLong}) {
    SCOPED_TRACE(::testing::Message() << "case " << due << ", " << blocks << " row blocks");
    std::vector<double> x[2], v[2], a[2], rho[2], x_filter[2], disp[2];
    std::vector<int> counts[2];
    for (int form = 0; form < 2; ++form) {
      RandomCell<E> c(true, 61, blocks);
      c.md.dt = 2.0e-3;
      c.md.pair_range = (due == kRowTooLong ? 1.0 : 2.1) * c.h;  // of the first filter
      c.batch = sph::single_member_batch<M>(c.md, n);
      Scatter ds(c.exec, n, "d"), fs(c.exec, 3 * n, "f");
      ds.items = fs.items = Scatter::Items::Members;
      if (blocks > 1) {
        ds.reserve_mirrors(3 * n);
        fs.reserve_mirrors(8 * n);
      }
      sph::NeighborList<M> pairs;
      pairs.keep_geometry = true;
      sph::filter_and_density<Box>(c.exec, c.batch, c.f, c.stored, pairs, false, ds);
      sph::compute_accelerations<Box>(c.exec, c.batch, c.f, c.f.v, pairs, false, fs);
      c.exec.fence();
      const int first_capacity = pairs.capacity;
      // The step.
      c.md.pair_range = 2.1 * c.h;
      c.batch = sph::single_member_batch<M>(c.md, n);
      if (due == kPairs || due == kRowTooLong) c.f.x_filter(5, 0) -= 0.15 * c.h;
      if (due == kStored) c.f.x_ref(7, 1) += 0.2 * c.h;
      sph::ScalarView<M> d_build("d_build", 1), d_filter("d_filter", 1);
      bool rest = true;  // the host runs the lists and the rest of the step
      if (form == 0) {
        sph::StepLaunchScratch<M> scratch;
        scratch.items = Kokkos::View<double* [3], M>("items", c.exec.concurrency());
        scratch.status = Kokkos::View<int*, M>("status", 1);
        ASSERT_TRUE(sph::step_launch_applies(c.exec, c.batch, pairs, ds, fs));
        const std::vector<double> rho_before = to_vector(c.f.rho);
        const sph::StepLaunchStatus status = sph::step_in_one_launch<Box>(c.exec, c.batch, c.f, c.stored, pairs, ds,
                                                                          fs, d_build, d_filter, scratch);
        rest = status != sph::kStepDone;
        EXPECT_EQ(rest, due == kStored || due == kRowTooLong);
        if (rest) {
          EXPECT_EQ(to_vector(c.f.rho), rho_before);
        }
        if (due == kRowTooLong) {
          auto h = Kokkos::create_mirror_view_and_copy(Kokkos::HostSpace(), pairs.counts);
          EXPECT_GT(*std::max_element(h.data(), h.data() + n), first_capacity);
        }
      } else {
        sph::kick_drift_and_displacement<Box>(c.exec, c.batch, c.f, d_build, d_filter);
        c.exec.fence();
      }
      if (rest) {
        const bool stored_due = sph::needs_rebuild(c.md.pair_range, c.md.list_cutoff, 0.0, d_build(0));
        const bool pairs_due = stored_due || sph::needs_rebuild(c.params.cutoff(), c.md.pair_range, 0.0, d_filter(0));
        EXPECT_EQ(stored_due, due == kStored);
        EXPECT_EQ(pairs_due, due != kNothing);
        if (stored_due) {
          sph::build_cell_list(c.exec, c.batch, 1, sph::cell_grid(c.L, c.range), c.f.x, c.cells);
          sph::build_neighbor_list<Box>(c.exec, c.batch, c.f.x, c.cells, c.stored, c.f.x_ref);
        }
        if (pairs_due) sph::filter_pairs<Box>(c.exec, c.batch, c.f.x, c.f.x_filter, c.stored, pairs);
        sph::compute_density<Box>(c.exec, c.batch, c.f, pairs, true, ds);
        sph::compute_accelerations<Box>(c.exec, c.batch, c.f, c.f.v_pred, pairs, true, fs);
        c.exec.fence();
      }
      if (due == kRowTooLong) {
        EXPECT_GT(pairs.capacity, first_capacity);
      }
      x[form] = to_vector(c.f.x);
      v[form] = to_vector(c.f.v);
      a[form] = to_vector(c.f.a);
      rho[form] = to_vector(c.f.rho);
      x_filter[form] = to_vector(c.f.x_filter);
      disp[form] = {d_build(0), d_filter(0)};
      auto h = Kokkos::create_mirror_view_and_copy(Kokkos::HostSpace(), pairs.counts);
      counts[form].assign(h.data(), h.data() + n);
    }
    EXPECT_EQ(disp[0], disp[1]);
    EXPECT_GT(disp[0][due == kStored ? 0 : 1], due == kStored || due != kNothing ? 0.1 : 0.0);
    EXPECT_EQ(counts[0], counts[1]);
    EXPECT_EQ(x_filter[0], x_filter[1]);
    EXPECT_EQ(x[0], x[1]);
    EXPECT_EQ(v[0], v[1]);
    EXPECT_EQ(a[0], a[1]);
    EXPECT_EQ(rho[0], rho[1]);
    EXPECT_GT(*std::max_element(rho[0].begin(), rho[0].end()), 0.0);
  }
}

TYPED_TEST(Neighbors, StepInOneLaunchEqualsALaunchPerPhase) {
  if constexpr (!std::is_same<typename TypeParam::memory_space, Kokkos::HostSpace>::value) {
    GTEST_SKIP() << "the step in one launch is a host code path";
  } else {
    expect_step_launch_equals_phases<TypeParam>(1);
    if (const int threads = TypeParam().concurrency(); threads > 1) expect_step_launch_equals_phases<TypeParam>(threads);
  }
}

// kick_drift_and_displacement (on host backends: blocks of particles through kick_drift_block) against the
// per-particle form that GPUs run (kick_drift_particle, then squared_displacement), bit for bit: positions,
// velocities and the member's largest displacements since the build and the filter, with a time step that
// carries particles across every face (Lees–Edwards remap included) and a count that leaves a partial block.
TYPED_TEST(Neighbors, KickDriftBlocksEqualParticleForm) {
  using E = TypeParam;
  using M = typename E::memory_space;
  using H = Kokkos::HostSpace;
  using Box = sph::LeesEdwardsBox;
  constexpr int n = 1003;
  const Box box{10.0, 3.7, 2.5};
  sph::MemberData md = sph::member_geometry(box, 2.3);
  md.dt = 0.5;
  md.strain_since_build = 0.02;
  md.strain_since_filter = 0.01;
  std::mt19937_64 gen(2024);
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  sph::Fields<H> ref = sph::make_fields<H>(n);
  for (int g = 0; g < n; ++g)
    for (int a = 0; a < 3; ++a) {
      ref.x(g, a) = box.L * u(gen);
      ref.v(g, a) = 2.0 * u(gen);
      ref.a(g, a) = 2.0 * u(gen);
      ref.x_ref(g, a) = ref.x(g, a) + 0.6 * u(gen);
      ref.x_filter(g, a) = ref.x(g, a) + 0.2 * u(gen);
    }
  sph::Fields<M> f = sph::make_fields<M>(n);
  Kokkos::deep_copy(f.x, ref.x);
  Kokkos::deep_copy(f.v, ref.v);
  Kokkos::deep_copy(f.a, ref.a);
  Kokkos::deep_copy(f.x_ref, ref.x_ref);
  Kokkos::deep_copy(f.x_filter, ref.x_filter);
  sph::ScalarView<M> d_build("d_build", 1), d_filter("d_filter", 1);
  E exec;
  sph::kick_drift_and_displacement<Box>(exec, sph::single_member_batch<M>(md, n), f, d_build, d_filter);
  exec.fence();

  double largest = 0.0, largest_filter = 0.0;
  int crossed = 0;
  for (int g = 0; g < n; ++g) {
    const double x0 = ref.x(g, 0);
    sph::kick_drift_particle(md, ref, g);
    if (std::fabs(ref.x(g, 0) - x0) > 0.5 * box.L) ++crossed;
    largest = std::max(largest, sph::squared_displacement(box, ref.x, ref.x_ref, md.strain_since_build, g));
    largest_filter = std::max(largest_filter, sph::squared_displacement(box, ref.x, ref.x_filter, md.strain_since_filter, g));
  }
  EXPECT_GT(crossed, 10);
  const auto x = Kokkos::create_mirror_view_and_copy(H(), f.x);
  const auto v = Kokkos::create_mirror_view_and_copy(H(), f.v);
  for (int g = 0; g < n; ++g)
    for (int a = 0; a < 3; ++a) {
      ASSERT_EQ(x(g, a), ref.x(g, a)) << "particle " << g << ", component " << a;
      ASSERT_EQ(v(g, a), ref.v(g, a)) << "particle " << g << ", component " << a;
    }
  const auto db = Kokkos::create_mirror_view_and_copy(H(), d_build);
  const auto df = Kokkos::create_mirror_view_and_copy(H(), d_filter);
  EXPECT_EQ(db(0), std::sqrt(largest));
  EXPECT_EQ(df(0), std::sqrt(largest_filter));
  EXPECT_GT(df(0), 0.0);
}

}  // namespace
