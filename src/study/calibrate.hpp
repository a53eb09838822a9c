// `sphshear calibrate`: the Cleary coefficient xi for which S_diss/Sigma_shear = 1 at a given h/s, with its
// standard error. An ensemble of runs at xi0 * {0.9, 1.0, 1.1} and several packing seeds is stepped together
// (run_ensemble_default), r = S_diss/Sigma_shear is fitted by a weighted straight line in xi and the line is
// solved for r = 1. docs/calibrate.md describes the method and its assumptions.
#pragma once

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "io/config.hpp"
#include "engine/run.hpp"

namespace sph {

// ---- Weighted straight line and its root ---------------------------------------------------------------

// y = c0 + c1 x by weighted least squares (weights 1/sigma^2), closed form. The covariance is (A^T W A)^-1,
// i.e. it takes the sigma as the true standard errors; chi2 = sum ((y - c0 - c1 x)/sigma)^2.
struct LineFit {
  double c0 = 0.0, c1 = 0.0;
  double var_c0 = 0.0, var_c1 = 0.0, cov_c0_c1 = 0.0;
  double chi2 = 0.0;
  int dof = 0;          // n_points - 2
  double p_value = 0.0; // fit::chi2_p_value(chi2, dof) (NaN for dof = 0)
  int n_points = 0;
};
// Throws std::invalid_argument for arrays of different sizes, fewer than 2 points, non-finite x or y, a sigma
// that is not finite and > 0, or x values that are all equal.
LineFit weighted_line_fit(const std::vector<double>& x, const std::vector<double>& y, const std::vector<double>& sigma);

// The x where the line equals `target`: x* = (target - c0)/c1, with the standard error propagated linearly from
// the covariance of (c0, c1): dx*/dc0 = -1/c1, dx*/dc1 = -x*/c1. `stderr_unscaled` uses the covariance as it
// is; `stderr_` multiplies it by `scale` = sqrt(max(1, chi2/dof)) (1 for dof = 0): scatter beyond the sigma
// (e.g. between packing seeds) widens the error, a chi2/dof below 1 does not shrink it.
struct LineRoot {
  double x = std::numeric_limits<double>::quiet_NaN();
  double stderr_ = std::numeric_limits<double>::quiet_NaN();
  double stderr_unscaled = std::numeric_limits<double>::quiet_NaN();
  double scale = 1.0;
};
// NaN x for a slope of 0.
LineRoot solve_line(const LineFit& fit, double target = 1.0);

// ---- The calibration -------------------------------------------------------------------------------------

struct CalibrateOptions {
  double h_over_s = 1.0;                       // (0, 3]
  int seeds = 2;                               // packing seeds packing.seed, packing.seed + 1, ... (>= 1)
  double xi0 = 23.9;                           // > 0
  std::vector<double> xi_factors{0.9, 1.0, 1.1};
  double total_strain = std::numeric_limits<double>::quiet_NaN();  // NaN: the input's (after --set)
  std::vector<std::string> overrides;          // "section.key=value", applied to every member
  std::string out_dir = "calibrate-runs";      // run files xi<xi>-seed<seed>.h5
  bool allow_long = false;                     // allow members above run.step_limit steps
  double low_pressure_limit = 1e-3;            // warn above this P_tot/Sigma_stiff
  RunOptions run;                              // progress, log, write_file (allow_long is ignored)
};

// The base case: the embedded default input with packing.perturbation = 0.2, the overrides, h/s and the
// total strain of the options; validated.
Config calibration_base(const CalibrateOptions& options);
// The members, xi-major: for each xi in xi0 * xi_factors, one per seed; output.file in out_dir. Throws
// ConfigError for out-of-range options (naming the option) and for overrides of keys that calibrate sets
// itself (fluid.xi, output.file, particles.h_over_s).
std::vector<Config> calibration_members(const CalibrateOptions& options);

struct CalibrationMember {
  double xi = 0.0;
  std::int64_t seed = 0;
  std::string file;
  bool ok = false;
  std::string error;
  double r = std::numeric_limits<double>::quiet_NaN();         // S_diss/Sigma_shear
  double r_stderr = std::numeric_limits<double>::quiet_NaN();
  double P_norm = std::numeric_limits<double>::quiet_NaN();    // P_tot/Sigma_stiff
  double P_norm_stderr = std::numeric_limits<double>::quiet_NaN();
  double resting_P_norm = std::numeric_limits<double>::quiet_NaN();  // P_tot of the packed state / Sigma_stiff
  std::int64_t steps = 0;
  double wall_seconds = 0.0;
};

struct Calibration {
  Config base;
  CalibrateOptions options;
  std::vector<CalibrationMember> members;
  bool fitted = false;  // false: too few usable members (see warnings)
  LineFit fit;
  LineRoot root;        // xi* with its error
  double xi_min = 0.0, xi_max = 0.0;  // sampled range (of the fitted members)
  // Cross-check: xi* of each seed's own line (seeds with >= 2 distinct usable xi), and, for >= 2 seeds, the
  // standard error of their mean, stddev/sqrt(n) (NaN otherwise). Members of one seed start from the same
  // packing, so their errors are correlated, which the fit above does not know.
  std::vector<std::int64_t> seed_ids;
  std::vector<double> seed_xi;
  double seed_spread_stderr = std::numeric_limits<double>::quiet_NaN();
  double Re = 0.0, Ma = 0.0;
  std::string created_utc;
  std::vector<std::string> warnings;
};

// The fit of a finished set of members (ok ones with finite r and r_stderr > 0), the root and the warnings
// (failed members, P_tot/Sigma_stiff above the low-pressure limit, extrapolation, a slope that is not positive).
void fit_calibration(Calibration& calibration);
// Runs the members (progress on options.run.log, default stderr), then fit_calibration. Throws ConfigError for
// bad options, RunError (code 3) for members above run.step_limit without allow_long.
Calibration run_calibration(const CalibrateOptions& options);

std::string format_calibration(const Calibration& calibration);
// The result file (sphshear-calibrate/1): xi*, its errors, the fit, the case and every member.
std::string calibration_to_toml(const Calibration& calibration);

}  // namespace sph
