// `sphshear predict`: the accuracy of an SPH shear flow at a user's resolution, from the fitted scaling laws
// of an analysis file (`sphshear analyze`): density error, dissipative viscosity error, kinetic and
// potential implicit viscosities and total pressure.
#pragma once

#include <string>
#include <vector>

namespace sph {

// The fitted laws as read from an analysis file (its /fits groups), and the range of the points they came
// from.
struct ScalingLaws {
  bool has_eq16 = false, has_eq17 = false, has_eq18 = false, has_eq19 = false;
  double k = 1.0;                                  // Eq. 16
  double a = 0.0, b = 0.0;                         // Eq. 17
  double mu_s = 0.0, I0 = 0.0;                     // Eq. 18
  double beta_inert = 0.0, beta_int = 0.0, m_int = 0.0;  // Eq. 19
  double threshold = 0.0;                          // S_diss within 0.5 % below this P_tot/Sigma_stiff (NaN: unknown)
  double x19_min = 0.0, x19_max = 0.0;             // range of Ma/Re^(1/2) of the fitted points
  // Measured (P_tot/Sigma_stiff, S_diss/Sigma_shear - 1) of the points, sorted by pressure, for the
  // dissipative deviation (no law: interpolated log-log between neighbouring measured points).
  std::vector<double> p_points, diss_points;
  std::string source;
};

ScalingLaws load_scaling_laws(const std::string& analysis_file);

struct PredictInput {
  double spacing, shear_rate, eta0, B;
  double rho0 = 1000.0, eos_exponent = 7.0;
};

struct Prediction {
  double Re, Ma, x19;
  double P_norm;          // P_tot/Sigma_stiff (Eq. 19)
  double P_tot;           // [Pa]
  double density_error;   // rho/rho0 - 1 (Eq. 16)
  double I;               // Ma / sqrt(P_norm)
  double pot_ratio;       // S_pot/P_tot (Eq. 18)
  double eta_pot_over_eta0;   // S_pot/Sigma_shear: potential implicit viscosity / eta0
  double eta_kin_over_eta0;   // |S_kin|/Sigma_shear (Eq. 17): kinetic implicit viscosity / eta0
  double diss_deviation;      // S_diss/Sigma_shear - 1 (log-log between neighbouring measured points; NaN outside)
  bool below_threshold;       // P_norm below the 0.5 % threshold
  std::vector<std::string> warnings;  // outside the fitted range, missing laws
};

Prediction predict(const ScalingLaws& laws, const PredictInput& in);
std::string format_prediction(const Prediction& p, const PredictInput& in, const ScalingLaws& laws);

}  // namespace sph
