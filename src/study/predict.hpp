// `sphshear predict`: the accuracy of an SPH shear flow at a user's resolution, from fitted scaling laws:
// density error, dissipative viscosity error, kinetic and potential implicit viscosities and total pressure.
// The laws come from an analysis file of `sphshear analyze` (PREFIX.h5), from its TOML form
// (PREFIX.laws.toml), or from the project's reference laws embedded in the binary
// (inputs/reference-laws.toml).
#pragma once

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "io/json.hpp"

namespace sph {

struct Analysis;

// Goodness of fit of one law (as the analysis reported it) and the covariance of its parameters, or why it is
// absent.
struct LawFitInfo {
  std::int64_t n_points = 0;   // points fitted
  std::int64_t dof = 0;
  double chi2 = std::numeric_limits<double>::quiet_NaN();
  double p_value = std::numeric_limits<double>::quiet_NaN();
  std::string note;            // absent law: why (e.g. "fit did not converge ..."); "" otherwise
  // The chi2/dof-scaled covariance of the law's parameters (fit::FitResult::covariance_scaled; its diagonal is
  // the square of the _stderr values), row-major n x n in the order of law_covariance_parameters(). Empty when
  // the file predates it (predict then uses the diagonal of the stderr values and says so).
  std::vector<double> covariance;
};

// The parameters of a law ("eq16" .. "eq19") in the order of its covariance matrix, which is the order of its
// fit (fits.hpp): eq16 (k), eq17 (a, b), eq18 (mu_s, I0), eq19 (beta_inert, beta_int, m_int). The derived
// Eq. 19 crossover x_c is not a fitted parameter and has no row. Throws std::invalid_argument for other names.
const std::vector<std::string>& law_covariance_parameters(const std::string& law);

// The fitted laws (the /fits groups of an analysis file), their standard errors (the headline, chi2/dof-scaled
// ones of docs/analysis.md), and the range of the points they came from.
struct ScalingLaws {
  bool has_eq16 = false, has_eq17 = false, has_eq18 = false, has_eq19 = false;
  double k = 1.0, k_stderr = 0.0;                           // Eq. 16
  double a = 0.0, a_stderr = 0.0, b = 0.0, b_stderr = 0.0;  // Eq. 17
  double mu_s = 0.0, mu_s_stderr = 0.0, I0 = 0.0, I0_stderr = 0.0;  // Eq. 18
  double beta_inert = 0.0, beta_inert_stderr = 0.0;         // Eq. 19
  double beta_int = 0.0, beta_int_stderr = 0.0;
  double m_int = 0.0, m_int_stderr = 0.0;
  double x_c = 0.0, x_c_stderr = 0.0;                       // Eq. 19 crossover (derived; not used by predict)
  LawFitInfo eq16_fit, eq17_fit, eq18_fit, eq19_fit;
  // S_diss within 0.5 % below this P_tot/Sigma_stiff (NaN: not bracketed); the bracket and its status
  // (fit::to_string(ThresholdStatus): bracketed, all_within, none_within, no_data).
  double threshold = std::numeric_limits<double>::quiet_NaN();
  double threshold_lower = std::numeric_limits<double>::quiet_NaN();
  double threshold_upper = std::numeric_limits<double>::quiet_NaN();
  std::string threshold_status = "no_data";
  double x19_min = 0.0, x19_max = 0.0;             // range of Ma/Re^(1/2) of the fitted points
  // Measured (P_tot/Sigma_stiff, S_diss/Sigma_shear - 1) of the points, sorted by pressure, for the
  // dissipative deviation (no law: interpolated log-log between neighbouring measured points).
  std::vector<double> p_points, diss_points;
  // Where the laws come from: sweep, tier, dates, code version (stored in the TOML form).
  std::string source;
  // Where they were read from (a file path, or the embedded reference): set by the loaders, not stored.
  std::string origin;
};

// The laws of an analysis in memory (what write_analysis stores as PREFIX.laws.toml).
ScalingLaws scaling_laws_from_analysis(const Analysis& analysis, const std::string& source);

// The TOML form (PREFIX.laws.toml, inputs/reference-laws.toml): every field but `origin`, with doubles written so
// that they read back to the same bits. parse_scaling_laws(scaling_laws_to_toml(L)) == L (origin aside).
std::string scaling_laws_to_toml(const ScalingLaws& laws);
// Parses the TOML form. Unknown tables or keys, missing keys, wrong types and inconsistent arrays throw
// std::runtime_error naming the key and `origin` (which also becomes laws.origin).
ScalingLaws parse_scaling_laws(const std::string& toml_text, const std::string& origin);

// Reads an analysis file of `sphshear analyze` (HDF5, sphshear-analysis/1) or a laws TOML file (told apart by
// the HDF5 signature).
ScalingLaws load_scaling_laws(const std::string& path);

// The project's reference laws: inputs/reference-laws.toml as embedded at build time.
ScalingLaws reference_scaling_laws();
extern const char* const reference_laws_origin;  // laws.origin of reference_scaling_laws()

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
