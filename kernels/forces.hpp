// Pair forces of the SPH momentum equation: the pressure force of Eq. 4 and the Cleary viscous force of
// Eq. 6, as a pointwise pair function, and the gather loop that sums them into accelerations for the batch's
// members (with the integrator's final kick in the same launch when asked).
#pragma once

#include <stdexcept>
#include <type_traits>

#include <Kokkos_Core.hpp>

#include "batch.hpp"
#include "cell_list.hpp"
#include "cubic_spline.hpp"
#include "pair_scatter.hpp"
#include "row_chunks.hpp"
#include "sph_params.hpp"
#include "types.hpp"

namespace sph {

// The pair forces of (i, j) as multiples of d = r_ij (nearest image, Lees–Edwards applied), with
// dv = v_ij of the same image:
//   f_ij^pot  = pot  d,  pot  = -m^2 (P_i/rho_i^2 + P_j/rho_j^2) g,
//   f_ij^diss = diss d,  diss = m^2 eta0 xi / (2 rho_i rho_j) (v_ij . r_ij)/(r_ij^2 + eps h^2) g,
// with grad W_ij = g d. The per-particle factors P/rho^2 and 1/rho come precomputed (kernels/density.hpp).
struct PairTerms {
  double pot, diss;
};

// The member's constants of the pair terms, computed once per particle outside the pair loops: a division
// stays in the loop otherwise (the compiler may not move a possibly trapping 1/h out of a loop that can run
// zero times). Each is the sub-expression the pair formula had, in the same order, so the results are the
// same bits.
struct PairConstants {
  double ih;      // 1/h
  double ih2;     // (1/h)^2
  double eps_h2;  // eps h^2
  double m2;      // m^2
  double visc;    // m^2 eta0 xi / 2
};
KOKKOS_INLINE_FUNCTION PairConstants pair_constants(const SPHParams& p) {
  PairConstants c;
  c.ih = 1.0 / p.h;
  c.ih2 = c.ih * c.ih;
  c.eps_h2 = p.epsilon * p.h * p.h;
  c.m2 = p.mass * p.mass;
  c.visc = 0.5 * c.m2 * p.eta0 * p.xi;
  return c;
}

// One division per pair: with c = 1 / (r (r^2 + eps h^2)), 1/r = c (r^2 + eps h^2) and 1/(r^2 + eps h^2) = c r.
// r = |d| comes from the caller (computed, or kept from the filter pass).
KOKKOS_INLINE_FUNCTION PairTerms pair_terms(const PairConstants& k, const double d[3], const double r, const double dv[3],
                                            double p_rho2_i, double p_rho2_j, double inv_rho_i, double inv_rho_j) {
  const double r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
  const double reg = r2 + k.eps_h2;
  const double c = 1.0 / (r * reg);
  const double g = CubicSpline::df(r * k.ih) * (c * reg) * k.ih2 * k.ih2;  // grad W_ij = g d
  const double vr = dv[0] * d[0] + dv[1] * d[1] + dv[2] * d[2];
  PairTerms t;
  t.pot = -k.m2 * (p_rho2_i + p_rho2_j) * g;
  t.diss = k.visc * (inv_rho_i * inv_rho_j) * vr * (c * r) * g;  // symmetric in (i, j) bit for bit
  return t;
}
KOKKOS_INLINE_FUNCTION PairTerms pair_terms(const PairConstants& k, const double d[3], const double dv[3],
                                            double p_rho2_i, double p_rho2_j, double inv_rho_i, double inv_rho_j) {
  const double r = math::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
  return pair_terms(k, d, r, dv, p_rho2_i, p_rho2_j, inv_rho_i, inv_rho_j);
}
KOKKOS_INLINE_FUNCTION PairTerms pair_terms(const SPHParams& p, const double d[3], const double dv[3], double p_rho2_i,
                                            double p_rho2_j, double inv_rho_i, double inv_rho_j) {
  return pair_terms(pair_constants(p), d, dv, p_rho2_i, p_rho2_j, inv_rho_i, inv_rho_j);
}

// The pair vector d, velocity difference dv (nearest image, Lees–Edwards applied) and |d| of entry q of row g
// (partner j), with xi and vi the coordinates of g: read from the list's kept geometry (Cached) or computed.
// The same bits either way: the filter pass computed them with the same expressions.
template <bool Cached, class Box, class MemorySpace>
KOKKOS_INLINE_FUNCTION double pair_vectors(const Box& box, const VectorView<MemorySpace>& x,
                                           const VectorView<MemorySpace>& vel, const NeighborList<MemorySpace>& nl,
                                           const double xi[3], const double vi[3], const int g, const int q, const int j,
                                           double d[3], double dv[3]) {
  if constexpr (Cached) {
    for (int a = 0; a < 3; ++a) {
      d[a] = nl.geometry(g, a, q);
      dv[a] = vi[a] - vel(j, a);
    }
    dv[2] += nl.geometry(g, 4, q);
    return nl.geometry(g, 3, q);
  } else {
    for (int a = 0; a < 3; ++a) {
      d[a] = xi[a] - x(j, a);
      dv[a] = vi[a] - vel(j, a);
    }
    box.minimum_image(d, dv);
    return math::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
  }
}

// a_i = (1/m) sum_j (f_ij^pot + f_ij^diss) with velocities `vel` (the predicted velocity in the integrator);
// with `kick`, also v_i += a_i dt/2 (v holds the half-step velocity then; no other particle reads it here).
// With a full list one launch gathers every pair twice. With a half list (list.half) a pair launch adds f_ij
// to i and f_ji = -f_ij to j through `scatter` (at least 3 K n entries), then a launch reads the sums (or one
// launch with a row block per work item, PairScatter::member_items): the pair coefficient is symmetric in
// (i, j) bit for bit, so Newton's third law holds exactly, also for a pair of two row blocks, which both
// rows compute. A list that kept its
// pair geometry (NeighborList::has_geometry, from filter_and_density at these positions) is read instead of
// recomputing the pair vectors.
template <class MemorySpace>
KOKKOS_INLINE_FUNCTION void finish_acceleration(const MemberData& md, const Fields<MemorySpace>& f, const int g,
                                                const double sum[3], const bool kick) {
  const double inv_m = 1.0 / md.params.mass, half = 0.5 * md.dt;
  for (int a = 0; a < 3; ++a) {
    const double ai = sum[a] * inv_m;
    f.a(g, a) = ai;
    if (kick) f.v(g, a) += ai * half;
  }
}

namespace detail {
// Row g of the force pass: the sum over g's pair-list entries of f_ij (its three components, in entry
// order), with f_ji = -f_ij added to j through `out` (Half) when j lies in g's row block `block` (a partner
// in another block computes f_ji in its own row: MemberData::blocks; Blocked = false: `block` is the whole
// member, no test per entry). TwoPass: the host's chunked form
// (kernels/row_chunks.hpp), which must give the same bits as the single loop (tests compare the two).
// Scalar accumulators (not an array) keep the sums in registers; the coordinates of g are read once (the
// scatter's stores could alias them for all the compiler knows).
struct ForceSum {
  double x, y, z;
};
template <bool TwoPass, bool Half, bool Atomic, bool Cached, class Box, bool Blocked = true, class MemorySpace>
KOKKOS_FORCEINLINE_FUNCTION ForceSum force_row(const MemberData& md, const Box& box, const Fields<MemorySpace>& f,
                                          const VectorView<MemorySpace>& vel, const NeighborList<MemorySpace>& nl,
                                          const int g, const RowRange& block, const ScatterRow<Atomic>& out) {
  const auto& x = f.x;
  const auto& p_over_rho2 = f.p_over_rho2;
  const auto& inv_rho = f.inv_rho;
  double sx = 0.0, sy = 0.0, sz = 0.0;
  const double pr_i = p_over_rho2(g), ir_i = inv_rho(g);
  const double xi[3] = {x(g, 0), x(g, 1), x(g, 2)}, vi[3] = {vel(g, 0), vel(g, 1), vel(g, 2)};
  const PairConstants pc = pair_constants(md.params);
  const int count = nl.count(g);
  if constexpr (TwoPass) {
    // The pair forces of a chunk in a vectorised loop, then the sums and the scatter in entry order; the
    // same expressions and order as the loop below.
    const int* const __restrict__ nb = row_pointer(nl.neighbors, g);
    const double* const __restrict__ xp = vector_pointer(x);
    const double* const __restrict__ vp = vector_pointer(vel);
    const double* const __restrict__ prp = p_over_rho2.data();
    const double* const __restrict__ irp = inv_rho.data();
    const double* __restrict__ gp = nullptr;
    int gs = 0;  // stride between the components of a row's kept geometry
    if constexpr (Cached) {
      gp = row_pointer(nl.geometry, g);
      gs = static_cast<int>(nl.geometry.stride(1));
    }
    double fb[3][kRowChunk];
    for (int q0 = 0; q0 < count; q0 += kRowChunk) {
      const int m = count - q0 < kRowChunk ? count - q0 : kRowChunk, mv = padded_count(m);
      // Whole vectors (the lanes past m hold the row's padding and are not summed).
      for (int u = 0; u < mv; ++u) {
        const int q = q0 + u, j = nb[q];
        double d[3], dv[3], r;
        if constexpr (Cached) {
          for (int a = 0; a < 3; ++a) {
            d[a] = gp[a * gs + q];
            dv[a] = vi[a] - vp[3 * j + a];
          }
          dv[2] += gp[4 * gs + q];
          r = gp[3 * gs + q];
        } else {
          for (int a = 0; a < 3; ++a) {
            d[a] = xi[a] - xp[3 * j + a];
            dv[a] = vi[a] - vp[3 * j + a];
          }
          box.minimum_image(d, dv);
          r = math::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
        }
        const PairTerms pt = pair_terms(pc, d, r, dv, pr_i, prp[j], ir_i, irp[j]);
        const double c = pt.pot + pt.diss;
        for (int a = 0; a < 3; ++a) fb[a][u] = c * d[a];
      }
      for (int u = 0; u < m; ++u) {
        sx += fb[0][u];
        sy += fb[1][u];
        sz += fb[2][u];
        if constexpr (Half) {
          const int j = nb[q0 + u];
          if (!Blocked || block.contains(j)) {
            out.add(3 * j, -fb[0][u]);
            out.add(3 * j + 1, -fb[1][u]);
            out.add(3 * j + 2, -fb[2][u]);
          }
        }
      }
    }
  } else {
    for (int q = 0; q < count; ++q) {
      const int j = nl.neighbor(g, q);
      double d[3], dv[3];
      const double r = pair_vectors<Cached>(box, x, vel, nl, xi, vi, g, q, j, d, dv);
      const PairTerms pt = pair_terms(pc, d, r, dv, pr_i, p_over_rho2(j), ir_i, inv_rho(j));
      const double c = pt.pot + pt.diss;
      const double fx = c * d[0], fy = c * d[1], fz = c * d[2];
      sx += fx;
      sy += fy;
      sz += fz;
      if constexpr (Half) {
        if (!Blocked || block.contains(j)) {
          out.add(3 * j, -fx);
          out.add(3 * j + 1, -fy);
          out.add(3 * j + 2, -fz);
        }
      }
    }
  }
  return ForceSum{sx, sy, sz};
}

// The pair loop of every particle g. Full list (Half = false): each pair of g gathered (every pair twice in
// all), then the final kick in the same launch. Half list: f_ij into g's own sum and f_ji = -f_ij into j's,
// through the scatter; a second launch reads the sums.
template <bool Half, bool Atomic, bool Cached, class Box, class ExecutionSpace, class MemorySpace>
void force_pairs(const ExecutionSpace& exec, const Batch<MemorySpace>& b, const Fields<MemorySpace>& f,
                 const VectorView<MemorySpace>& vel, const NeighborList<MemorySpace>& nl,
                 const PairScatter<ExecutionSpace>& sc, const bool kick) {
  const Fields<MemorySpace> fields = f;
  Kokkos::parallel_for(
      Half ? "sph::forces_pairs" : "sph::forces", Kokkos::RangePolicy<ExecutionSpace>(exec, 0, b.work()),
      KOKKOS_LAMBDA(const int t) {
        const int k = b.member(t), g = b.particle(t);
        const MemberData md = b.members(k);
        if (md.phase != kPhaseInStep) return;  // the device-resident step: not stepping now
        const Box box = BoxOf<Box>::make(md);
        int id = 0;
        ScatterRow<Atomic> out{nullptr};
        // Plain ifs on Half: nvcc does not let an extended lambda capture a variable first inside an if constexpr.
        if (Half) {
          id = sc.acquire();
          out = sc.template row<Atomic>(id);
        }
        const RowRange block = block_range_of(g, k, b.n, md.blocks);
        const ForceSum s =
            force_row<kTwoPassRows<MemorySpace>, Half, Atomic, Cached, Box>(md, box, fields, vel, nl, g, block, out);
        if (Half) {
          out.add(3 * g, s.x);
          out.add(3 * g + 1, s.y);
          out.add(3 * g + 2, s.z);
          sc.release(id);
        } else {
          const double sum[3] = {s.x, s.y, s.z};
          finish_acceleration(md, fields, g, sum, kick);
        }
      });
}

// Row block s of member k of the half-list force pass (PairScatter::member_items, MemberData::blocks; s below
// the member's blocks): the rows of the block in order, adding into copy 0 of the scatter, then the block's
// accelerations (and the kick) from the sums. With one block per member these are the same operations in
// the same order as force_pairs and the reading launch on one thread.
template <bool Cached, class Box, class ExecutionSpace, class MemorySpace>
KOKKOS_INLINE_FUNCTION void force_block(const Batch<MemorySpace>& b, const Fields<MemorySpace>& fields,
                                        const VectorView<MemorySpace>& vel, const NeighborList<MemorySpace>& nl,
                                        const PairScatter<ExecutionSpace>& sc, const int k, const int s,
                                        const bool kick) {
  const int n = b.n;
  const MemberData md = b.members(k);
  const RowRange block = block_range(k, n, md.blocks, s);
  const Box box = BoxOf<Box>::make(md);
  const ScatterRow<false> out = sc.template row<false>(0);
  constexpr bool two_pass = kTwoPassRows<MemorySpace>;
  Fields<MemorySpace> read = fields;  // what the rows read (the mirror's copies, below)
  VectorView<MemorySpace> read_vel = vel;
  auto rows = [&](auto blocked) {
    for (int g = block.first; g < block.last; ++g) {
      const ForceSum sum =
          force_row<two_pass, true, false, Cached, Box, decltype(blocked)::value>(md, box, read, read_vel, nl, g, block, out);
      out.add(3 * g, sum.x);
      out.add(3 * g + 1, sum.y);
      out.add(3 * g + 2, sum.z);
    }
  };
  // With row blocks, what the rows read of the member's partners (velocities, P/rho^2, 1/rho and, without
  // kept geometry, positions) from a mirror copied here (PairScatter::mirrors; the same values, so the same
  // bits).
  const int id = sc.acquire();
  const std::size_t total = vel.extent(0);
  double* const mirror = md.blocks > 1 ? sc.mirror(id, (Cached ? 5 : 8) * total) : nullptr;
  if (mirror) {
    const std::size_t first = static_cast<std::size_t>(k) * n, last = first + n;
    double* const mv = mirror;
    double* const mp = mirror + 3 * total;
    double* const mr = mirror + 4 * total;
    for (std::size_t e = 3 * first; e < 3 * last; ++e) mv[e] = vel.data()[e];
    for (std::size_t e = first; e < last; ++e) {
      mp[e] = fields.p_over_rho2.data()[e];
      mr[e] = fields.inv_rho.data()[e];
    }
    read.p_over_rho2 = ScalarView<MemorySpace>(mp, total);
    read.inv_rho = ScalarView<MemorySpace>(mr, total);
    read_vel = VectorView<MemorySpace>(mv, total);
    if constexpr (!Cached) {
      double* const mx = mirror + 5 * total;
      for (std::size_t e = 3 * first; e < 3 * last; ++e) mx[e] = fields.x.data()[e];
      read.x = VectorView<MemorySpace>(mx, total);
    }
  }
  if (md.blocks > 1)
    rows(std::true_type{});
  else
    rows(std::false_type{});
  sc.release(id);
  for (int g = block.first; g < block.last; ++g) {
    const double sum[3] = {sc.take_first(3 * g), sc.take_first(3 * g + 1), sc.take_first(3 * g + 2)};
    finish_acceleration(md, fields, g, sum, kick);
  }
}

// The half-list force pass with one row block of a member per work item (force_block), in one launch.
template <bool Cached, class Box, class ExecutionSpace, class MemorySpace>
void force_members(const ExecutionSpace& exec, const Batch<MemorySpace>& b, const Fields<MemorySpace>& f,
                   const VectorView<MemorySpace>& vel, const NeighborList<MemorySpace>& nl,
                   const PairScatter<ExecutionSpace>& sc, const bool kick) {
  const Fields<MemorySpace> fields = f;
  const int per_member = b.max_blocks;
  for_member_items(
      "sph::forces_members", exec, b.n_tasks * per_member,
      KOKKOS_LAMBDA(const int item) {
        const int k = b.tasks(item / per_member), s = item % per_member;
        if (s < b.members(k).blocks) force_block<Cached, Box>(b, fields, vel, nl, sc, k, s, kick);
      });
}

// The instantiation for the list's kind and the scatter's.
template <bool Cached, class Box, class ExecutionSpace, class MemorySpace>
void force_launch(const ExecutionSpace& exec, const Batch<MemorySpace>& b, const Fields<MemorySpace>& f,
                  const VectorView<MemorySpace>& vel, const NeighborList<MemorySpace>& nl,
                  const PairScatter<ExecutionSpace>& sc, const bool kick) {
  if (!nl.half)
    force_pairs<false, false, Cached, Box>(exec, b, f, vel, nl, sc, kick);
  else if (sc.atomic)
    force_pairs<true, true, Cached, Box>(exec, b, f, vel, nl, sc, kick);
  else
    force_pairs<true, false, Cached, Box>(exec, b, f, vel, nl, sc, kick);
}
}  // namespace detail

template <class Box, class ExecutionSpace, class MemorySpace>
void compute_accelerations(const ExecutionSpace& exec, const Batch<MemorySpace>& batch, const Fields<MemorySpace>& f,
                           const VectorView<MemorySpace>& vel, const NeighborList<MemorySpace>& list, bool kick,
                           const PairScatter<ExecutionSpace>& scatter) {
  const Batch<MemorySpace> b = batch;
  const Fields<MemorySpace> fields = f;
  if (list.half && scatter.entries() < 3 * static_cast<int>(f.x.extent(0)))
    throw std::logic_error("compute_accelerations: the half list's scatter has fewer than 3 entries per particle");
  if constexpr (std::is_same<MemorySpace, Kokkos::HostSpace>::value) {
    if (list.half && scatter.member_items(exec, b.block_items, b.blocked)) {
      if (list.has_geometry())
        detail::force_members<true, Box>(exec, b, f, vel, list, scatter, kick);
      else
        detail::force_members<false, Box>(exec, b, f, vel, list, scatter, kick);
      return;
    }
  }
  if (list.has_geometry())
    detail::force_launch<true, Box>(exec, b, f, vel, list, scatter, kick);
  else
    detail::force_launch<false, Box>(exec, b, f, vel, list, scatter, kick);
  if (!list.half) return;
  const PairScatter<ExecutionSpace> sc = scatter;
  Kokkos::parallel_for(
      "sph::forces", Kokkos::RangePolicy<ExecutionSpace>(exec, 0, b.work()), KOKKOS_LAMBDA(const int t) {
        const int k = b.member(t), g = b.particle(t);
        const MemberData md = b.members(k);
        if (md.phase != kPhaseInStep) return;
        const double sum[3] = {sc.take(3 * g), sc.take(3 * g + 1), sc.take(3 * g + 2)};
        finish_acceleration(md, fields, g, sum, kick);
      });
}

// One cell, no batch (tests, benchmarks): accelerations from `vel` (full or half list), no kick.
template <class ExecutionSpace, class MemorySpace, class Box>
void compute_accelerations(const ExecutionSpace& exec, const Box& box, const SPHParams& params,
                           const Fields<MemorySpace>& f, const VectorView<MemorySpace>& vel,
                           const NeighborList<MemorySpace>& list) {
  MemberData m = member_geometry(box, params.cutoff());
  m.params = params;
  const int total = static_cast<int>(f.x.extent(0));
  const PairScatter<ExecutionSpace> scatter =
      list.half ? PairScatter<ExecutionSpace>(exec, 3 * total, "sph::force_scatter") : PairScatter<ExecutionSpace>();
  compute_accelerations<Box>(exec, single_member_batch<MemorySpace>(m, total), f, vel, list, false, scatter);
}

}  // namespace sph
