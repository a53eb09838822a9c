// Fitted scaling laws (laws/laws.hpp) as data: their parameters with standard errors and covariances, the
// goodness of each fit, the S_diss threshold and the measured points behind them; their TOML form
// (PREFIX.laws.toml of `sphshear analyze`, inputs/reference-laws.toml) and the readers of that form and of
// an analysis file. `sphshear predict` (study/predict.hpp) uses them.
#pragma once

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "laws/laws.hpp"

namespace sph {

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
// fit (laws::LawInfo::parameters): eq16 (k), eq17 (a, b), eq18 (mu_s, I0), eq19 (beta_inert, beta_int, m_int).
// The derived Eq. 19 crossover x_c is not a fitted parameter and has no row. Throws std::invalid_argument for
// other names.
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

// Where each law lives in ScalingLaws: whether it is present, its fit, and the value and standard error of
// each of its parameters, in the order of laws::LawInfo::parameters followed by its derived ones.
struct ScalingLawFields {
  // (Aliases: nvcc's host pass writes a plain member-pointer declaration with parentheses, which GCC warns of.)
  using Flag = bool ScalingLaws::*;
  using Fit = LawFitInfo ScalingLaws::*;
  using Value = double ScalingLaws::*;
  laws::Law law;
  Flag present;
  Fit fit;
  std::vector<Value> value, stderr_;
};
// The four laws, in the order of laws::all().
const std::vector<ScalingLawFields>& scaling_law_fields();

// Sets x19_min and x19_max from the points' Ma/Re^(1/2), and p_points and diss_points from their
// (P_tot/Sigma_stiff, S_diss/Sigma_shear - 1) with P_tot > 0 and a finite deviation, sorted by pressure.
void set_measured_points(ScalingLaws& laws, const std::vector<double>& x19, const std::vector<double>& p_norm,
                         const std::vector<double>& diss_dev);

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

}  // namespace sph
