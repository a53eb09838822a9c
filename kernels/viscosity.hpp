// The pair terms of the SPH momentum equation: the pressure force of Eq. 4 and an artificial viscous force,
// as pointwise pair functions of the pair vector d = r_ij and velocity difference dv = v_ij of the nearest
// image (Lees–Edwards applied), with grad W_ij = g d:
//   f_ij^pot  = pot d,  pot = -m^2 (P_i/rho_i^2 + P_j/rho_j^2) g,
//   f_ij^diss = diss e, with e and diss given by the viscosity model:
//     Cleary (Eq. 6, the default):  e = d,  diss = m^2 eta0 xi / (2 rho_i rho_j) (v_ij . r_ij) / (r_ij^2 + eps h^2) g;
//     Morris (Morris, Fox & Zhu 1997, J. Comput. Phys. 136, 214, Eq. 8 with mu_i = mu_j = eta0):
//                                    e = dv, diss = 2 m^2 eta0 / (rho_i rho_j) r_ij^2 / (r_ij^2 + eps h^2) g.
// Both are symmetric in (i, j) bit for bit (f_ji = -f_ij exactly). The per-particle factors P/rho^2 and 1/rho
// come precomputed (kernels/density.hpp). A viscosity model is one struct below and one entry of the
// registry (kernels/pair_model.hpp).
#pragma once

#include <Kokkos_Core.hpp>

#include "math.hpp"
#include "sph_params.hpp"

namespace sph {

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
  double visc;    // the viscosity model's coefficient (Cleary: m^2 eta0 xi / 2; Morris: 2 m^2 eta0)
};

// The Cleary viscous force along r_ij (Eq. 6 of the paper).
struct ClearyViscosity {
  static constexpr const char* name = "cleary";  // fluid.viscosity
  KOKKOS_INLINE_FUNCTION static double coefficient(const SPHParams& p, const double m2) {
    return 0.5 * m2 * p.eta0 * p.xi;
  }
  // diss from the pair's pieces: ir = 1/(rho_i rho_j), r2 = |d|^2, reg_inv = 1/(r2 + eps h^2).
  KOKKOS_INLINE_FUNCTION static double diss(const PairConstants& k, const double ir, const double d[3],
                                            const double /*r2*/, const double reg_inv, const double dv[3],
                                            const double g) {
    const double vr = dv[0] * d[0] + dv[1] * d[1] + dv[2] * d[2];
    return k.visc * ir * vr * reg_inv * g;
  }
  // The direction e of f^diss.
  KOKKOS_INLINE_FUNCTION static const double* along(const double d[3], const double* /*dv*/) { return d; }
  // f_ij = f^pot + f^diss, as (pot + diss) d (one product per component).
  KOKKOS_INLINE_FUNCTION static void force(const PairTerms& t, const double d[3], const double* /*dv*/,
                                           double f[3]) {
    const double c = t.pot + t.diss;
    for (int a = 0; a < 3; ++a) f[a] = c * d[a];
  }
};

// The Morris viscous force along v_ij (a discretisation of eta0 lap v that conserves linear but not angular
// momentum).
struct MorrisViscosity {
  static constexpr const char* name = "morris";  // fluid.viscosity
  KOKKOS_INLINE_FUNCTION static double coefficient(const SPHParams& p, const double m2) {
    return 2.0 * m2 * p.eta0;
  }
  KOKKOS_INLINE_FUNCTION static double diss(const PairConstants& k, const double ir, const double* /*d*/,
                                            const double r2, const double reg_inv, const double* /*dv*/,
                                            const double g) {
    return k.visc * ir * r2 * reg_inv * g;
  }
  KOKKOS_INLINE_FUNCTION static const double* along(const double* /*d*/, const double dv[3]) { return dv; }
  KOKKOS_INLINE_FUNCTION static void force(const PairTerms& t, const double d[3], const double dv[3], double f[3]) {
    for (int a = 0; a < 3; ++a) f[a] = t.pot * d[a] + t.diss * dv[a];
  }
};

template <class Model>
KOKKOS_INLINE_FUNCTION PairConstants pair_constants(const SPHParams& p) {
  PairConstants c;
  c.ih = 1.0 / p.h;
  c.ih2 = c.ih * c.ih;
  c.eps_h2 = p.epsilon * p.h * p.h;
  c.m2 = p.mass * p.mass;
  c.visc = Model::Viscosity::coefficient(p, c.m2);
  return c;
}

// One division per pair: with c = 1 / (r (r^2 + eps h^2)), 1/r = c (r^2 + eps h^2) and 1/(r^2 + eps h^2) = c r.
// r = |d| comes from the caller (computed, or kept from the filter pass).
template <class Model>
KOKKOS_INLINE_FUNCTION PairTerms pair_terms(const PairConstants& k, const double d[3], const double r,
                                            const double dv[3], double p_rho2_i, double p_rho2_j, double inv_rho_i,
                                            double inv_rho_j) {
  const double r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
  const double reg = r2 + k.eps_h2;
  const double c = 1.0 / (r * reg);
  const double g = Model::Kernel::df(r * k.ih) * (c * reg) * k.ih2 * k.ih2;  // grad W_ij = g d
  PairTerms t;
  t.pot = -k.m2 * (p_rho2_i + p_rho2_j) * g;
  t.diss = Model::Viscosity::diss(k, inv_rho_i * inv_rho_j, d, r2, c * r, dv, g);
  return t;
}
template <class Model>
KOKKOS_INLINE_FUNCTION PairTerms pair_terms(const PairConstants& k, const double d[3], const double dv[3],
                                            double p_rho2_i, double p_rho2_j, double inv_rho_i, double inv_rho_j) {
  const double r = math::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
  return pair_terms<Model>(k, d, r, dv, p_rho2_i, p_rho2_j, inv_rho_i, inv_rho_j);
}

}  // namespace sph
