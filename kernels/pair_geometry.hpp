// Pair geometry of the periodic cell: the minimum-image pair vector r_ij = r_i - r_j and the velocity
// difference v_ij = v_i - v_j of the nearest image, with the Lees–Edwards shift and velocity jump applied
// here, once, so that no kernel can forget them.
//
// Axes: x gradient, y vorticity, z flow. Box [-L/2, L/2)^3. The image of the cell across +x sits at
// r + L e_x + delta e_z and moves with v + shear_rate L e_z, delta = (shear_rate L t) mod L.
#pragma once

#include "math.hpp"

namespace sph {

// Nearest periodic image of a coordinate difference d: subtracts whole box lengths until |d| <= L/2.
// For |d| < 1.5 L this is d - L rint(d/L) (rint rounds ties to even, so d = +-L/2 stays as it is here too);
// it is odd, wrap(-d) = -wrap(d) exactly, which keeps pair forces antisymmetric bit for bit, and branch-only:
// no libm rounding call in the innermost loops. Valid for |d| < 2.5 L, which holds for any pair of wrapped
// positions after a Lees–Edwards shift (|d_z| < L + delta < 2L).
KOKKOS_INLINE_FUNCTION double wrap_difference(double d, double L) {
  const double half = 0.5 * L;
  if (d > half) d -= L;
  if (d > half) d -= L;
  if (d < -half) d += L;
  if (d < -half) d += L;
  return d;
}

// The same for |d| < 1.5 L, e.g. the difference of two coordinates in the box: one conditional correction each
// way, where wrap_difference's second ones could not fire (after the first, |d| <= L/2), so the same result,
// bit for bit, with half the compares.
KOKKOS_INLINE_FUNCTION double wrap_box_difference(double d, double L) {
  const double half = 0.5 * L;
  if (d > half) d -= L;
  if (d < -half) d += L;
  return d;
}

// The image index n of d_x -> d_x - n L for |d_x| < 1.5 L (positions in the box), with the tie rule of
// wrap_difference: n = +1 means the nearest image of j lies across +x of the box (i near +x, j near -x).
KOKKOS_INLINE_FUNCTION double image_index(double d, double L) {
  const double half = 0.5 * L;
  return d > half ? 1.0 : (d < -half ? -1.0 : 0.0);
}

// Lees–Edwards boundaries: shear in z across x.
struct LeesEdwardsBox {
  double L;          // edge length
  double offset;     // delta in [0, L)
  double jump;       // velocity jump shear_rate * L across the x faces

  // Pair vector d = r_i - r_j (in: raw coordinate differences; out: nearest image) and, when dv != nullptr,
  // velocity difference of the same image. n = image_index(dx) (rint(dx/L) for |dx| < L); dx -= nL;
  // dz -= n delta; dv_z -= n jump; then plain periodic wrap of dy and dz. The raw differences are those of
  // positions in the box (|d| < L), so dy needs one correction at most; dz, shifted by up to delta < L, two.
  KOKKOS_INLINE_FUNCTION void minimum_image(double d[3], double dv[3]) const {
    const double n = image_index(d[0], L);
    d[0] -= n * L;
    d[2] -= n * offset;
    if (dv) dv[2] -= n * jump;
    d[1] = wrap_box_difference(d[1], L);
    d[2] = wrap_difference(d[2], L);
  }
  KOKKOS_INLINE_FUNCTION void minimum_image(double d[3]) const { minimum_image(d, nullptr); }
  // The z offset of the images across the x faces, for the cell list's shifted windows: an image across +x
  // sits at z + delta, one across -x at z - delta.
  KOKKOS_INLINE_FUNCTION double seam_shift() const { return offset; }
};

// Plain periodic boundaries in all three directions (the reference that Lees–Edwards must equal when the
// shear rate is 0, and the geometry of the packing stage).
struct PeriodicBox {
  double L;

  KOKKOS_INLINE_FUNCTION void minimum_image(double d[3], double* /*dv*/) const {
    d[0] -= image_index(d[0], L) * L;
    d[1] = wrap_box_difference(d[1], L);
    d[2] = wrap_box_difference(d[2], L);
  }
  KOKKOS_INLINE_FUNCTION void minimum_image(double d[3]) const { minimum_image(d, nullptr); }
  KOKKOS_INLINE_FUNCTION double seam_shift() const { return 0.0; }
};

}  // namespace sph
