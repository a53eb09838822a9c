// `sphshear analyze SWEEP.h5`: per-class quantities of the paper's figures with propagated standard
// errors, the fits of the scaling laws, Eqs. 16–19 (laws/laws.hpp), and of the S_diss threshold (fits.hpp),
// the fitted laws (laws/scaling_laws.hpp), and the table (CSV, HDF5) and a Markdown report that sets each
// fitted value beside the paper's statement. docs/analysis.md has the definitions.
#pragma once

#include <cmath>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "io/json.hpp"
#include "laws/scaling_laws.hpp"
#include "study/fits.hpp"

namespace sph {

// Arrangement of a run's particles over its averaging window, from its structure samples (docs/physics.md,
// "Structure of a state"): the branch a run sits on. Unknown for runs without structure samples.
enum class Arrangement { Unknown = 0, Disordered = 1, Layered = 2 };
const char* to_string(Arrangement a);  // "unknown", "disordered", "layered"
// Throws std::invalid_argument for another name.
Arrangement arrangement_from_string(const std::string& name);

// One complete class of a sweep, or one seed's run of it: the normalised results and the derived quantities.
// A class's values are the mean over its seeds' values (mean_over_seeds, averaging.hpp), quantity by quantity.
struct AnalysisPoint {
  int class_id = 0;
  int seeds = 1;                               // runs combined (1 for a seed's own point)
  std::int64_t seed = -1;                      // packing.seed of a seed's own point (-1 for a class)
  Arrangement arrangement = Arrangement::Unknown;  // of a seed's run; of a class: its seeds' if they agree
  double diss_spread = NAN;                    // S_diss spread between seeds / rms within-run error (NaN: 1 seed)
  double max_abs_drift = NAN;                  // largest |drift| of the runs (Estimate::drift)
  double Re = 0, Ma = 0;
  double rho_dev = 0, rho_dev_stderr = 0;      // rho/rho0 - 1
  double P_norm = 0, P_norm_stderr = 0;        // P_tot/Sigma_stiff
  double diss_dev = 0, diss_dev_stderr = 0;    // S_diss/Sigma_shear - 1
  double kin = 0, kin_stderr = 0;              // S_kin/Sigma_shear (signed; the figures use |.|)
  double Re_over_I = 0, Re_over_I_stderr = 0;  // Re/I
  double pot_ratio = 0, pot_ratio_stderr = 0;  // S_pot/P_tot
  double J = 0, J_stderr = 0;                  // (Ma/I)^2 = P_tot/Sigma_stiff
  double x19 = 0;                              // Ma/Re^(1/2) (exact)
};

// The points of a sweep file (sphshear-sweep/1): each complete class's seeds, and the classes as the mean over
// their seeds. With `branch` other than Unknown only the seeds on that branch count (classes without one drop
// out). Sweep files without per-seed data (one run per class) give one seed per class.
struct SweepPoints {
  std::vector<AnalysisPoint> classes, seeds;
};
SweepPoints load_sweep_points(const std::string& sweep_file, Arrangement branch = Arrangement::Unknown);
// The classes of load_sweep_points.
std::vector<AnalysisPoint> load_analysis_points(const std::string& sweep_file);
// A class point from its seeds' points (all of one class): each quantity by mean_over_seeds.
AnalysisPoint combine_seed_points(const std::vector<AnalysisPoint>& seeds);

// A class whose seeds sit on more than one branch: each branch's seeds combined apart.
struct BranchSplit {
  int class_id = 0;
  std::vector<AnalysisPoint> branches;  // one combined point per arrangement, seeds = its members
  std::vector<std::vector<std::int64_t>> members;  // packing seeds of each branch
};

struct Analysis {
  std::vector<AnalysisPoint> points;
  std::vector<AnalysisPoint> seed_points;  // the seeds behind `points` (may be empty: points given directly)
  std::vector<BranchSplit> branches;       // classes with seeds on more than one branch
  Arrangement branch = Arrangement::Unknown;  // the branch the fits are restricted to (Unknown: all seeds)
  std::optional<fit::Eq16Fit> eq16;
  std::optional<fit::Eq17Fit> eq17;
  std::optional<fit::Eq18Fit> eq18;
  std::optional<fit::Eq19Fit> eq19;
  fit::DissipativeThreshold threshold;
  std::vector<std::string> notes;  // fits that could not be made, and why
};

Analysis analyze_points(const std::vector<AnalysisPoint>& points);
// The analysis of a sweep's points: the fits on the classes, with the seeds and the branch splits kept.
Analysis analyze_sweep_points(const SweepPoints& points, Arrangement branch = Arrangement::Unknown);

// The laws of an analysis in memory (what write_analysis stores as PREFIX.laws.toml): the fitted ones with their
// parameters, fit statistics and covariance, the absent ones with the note that says why.
ScalingLaws scaling_laws_from_analysis(const Analysis& analysis, const std::string& source);

// Writes PREFIX.h5 (the layout of docs/analysis.md, read by scripts/plot_figures.py), PREFIX.csv, PREFIX.md and
// PREFIX.laws.toml (the fitted laws in the TOML form of laws/scaling_laws.hpp, read by `sphshear predict --fits`).
// `source` names the sweep file; `laws_source` describes where the laws come from (sweep, tier, dates,
// code version: see describe_sweep) and goes into the laws file and the HDF5 attribute laws_source (default:
// "analysis of SOURCE").
void write_analysis(const Analysis& analysis, const std::string& prefix, const std::string& source,
                    const std::string& laws_source = "");

// One line on a sweep file for the laws' `source`: "sweep 'paper-table1', tier 'smoke', 3 of 27 classes
// complete, h/s = 1, xi = 23.9, sweep file updated 2026-...Z by sphshear 0.1.0".
std::string describe_sweep(const std::string& sweep_file);

std::string format_analysis_report(const Analysis& analysis, const std::string& source);
// The fits as one JSON object (`analyze --json`; docs/output.md): each law's parameters with their standard
// errors, its goodness of fit and the points it used, the threshold, the notes, and the classes analysed.
Json analysis_json(const Analysis& analysis, const std::string& source);

}  // namespace sph
