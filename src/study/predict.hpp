// `sphshear predict`: the accuracy of an SPH shear flow at a user's resolution, from fitted scaling laws:
// density error, dissipative viscosity error, kinetic and potential implicit viscosities and total pressure.
// The laws come from an analysis file of `sphshear analyze` (PREFIX.h5), from its TOML form
// (PREFIX.laws.toml), or from the project's reference laws embedded in the binary
// (inputs/reference-laws.toml); laws/scaling_laws.hpp reads them.
#pragma once

#include <string>
#include <vector>

#include "io/json.hpp"
#include "laws/scaling_laws.hpp"

namespace sph {

struct PredictInput {
  double spacing, shear_rate, eta0, B;
  double rho0 = 1000.0, eos_exponent = 7.0;
};

// A quantity is NaN when the laws it needs are absent; `unavailable` then says which and why.
// Each law-based quantity has a standard error: first-order propagation of the (scaled) covariances of the
// parameters of the laws it uses, sigma^2 = sum over those laws of J C J^T, with J the numerical Jacobian of the
// quantity with respect to that law's parameters (central differences); the laws are independent fits. It is NaN
// when the quantity is, or when a law it uses has no finite covariance (e.g. dof = 0). The interpolated
// dissipative deviation has none.
struct Prediction {
  double Re, Ma, x19;
  double P_norm, P_norm_stderr;                // P_tot/Sigma_stiff (Eq. 19)
  double P_tot, P_tot_stderr;                  // [Pa]
  double density_error, density_error_stderr;  // rho/rho0 - 1 (Eqs. 19, 16)
  double I, I_stderr;                          // Ma / sqrt(P_norm) (Eq. 19)
  double pot_ratio, pot_ratio_stderr;          // S_pot/P_tot (Eqs. 19, 18)
  double eta_pot_over_eta0, eta_pot_stderr;    // S_pot/Sigma_shear: potential implicit viscosity / eta0 (Eqs. 19, 18)
  double eta_kin_over_eta0, eta_kin_stderr;    // |S_kin|/Sigma_shear: kinetic implicit viscosity / eta0 (Eqs. 19, 17)
  double diss_deviation;      // S_diss/Sigma_shear - 1 (log-log between neighbouring measured points; NaN outside)
  // Laws used without a stored covariance (older files): their parameters are taken as uncorrelated.
  std::vector<std::string> diagonal_only;  // "Eq. 19", ...
  bool below_threshold;       // P_norm below the 0.5 % threshold
  std::vector<std::string> unavailable;  // "density error: no fit of Eq. 16 (...)" for each quantity not predicted
  std::vector<std::string> warnings;     // outside the fitted range
};

Prediction predict(const ScalingLaws& laws, const PredictInput& in);
std::string format_prediction(const Prediction& p, const PredictInput& in, const ScalingLaws& laws);
// The same prediction as one JSON object (`predict --json`; docs/output.md).
Json prediction_json(const Prediction& p, const PredictInput& in, const ScalingLaws& laws);

}  // namespace sph
