// `sphshear analyze SWEEP.h5`: per-class quantities of the paper's figures with propagated standard
// errors, the fits of Eqs. 16–19 and of the S_diss threshold (fits.hpp), and the table (CSV, HDF5) and a
// Markdown report that sets each fitted value beside the paper's statement. docs/analysis.md has the
// definitions.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "fits.hpp"

namespace sph {

// One complete class of a sweep: the normalised results of its run and the derived quantities.
struct AnalysisPoint {
  int class_id = 0;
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

// Reads the complete classes of a sweep file (sphshear-sweep/1).
std::vector<AnalysisPoint> load_analysis_points(const std::string& sweep_file);

struct Analysis {
  std::vector<AnalysisPoint> points;
  std::optional<fit::Eq16Fit> eq16;
  std::optional<fit::Eq17Fit> eq17;
  std::optional<fit::Eq18Fit> eq18;
  std::optional<fit::Eq19Fit> eq19;
  fit::DissipativeThreshold threshold;
  std::vector<std::string> notes;  // fits that could not be made, and why
};

Analysis analyze_points(const std::vector<AnalysisPoint>& points);

// Writes PREFIX.h5 (the layout of docs/analysis.md, read by scripts/plot_figures.py), PREFIX.csv, PREFIX.md and
// PREFIX.laws.toml (the fitted laws in the TOML form of predict.hpp, read by `sphshear predict --fits`).
// `source` names the sweep file; `laws_source` describes where the laws come from (sweep, tier, dates,
// code version: see describe_sweep) and goes into the laws file and the HDF5 attribute laws_source (default:
// "analysis of SOURCE").
void write_analysis(const Analysis& analysis, const std::string& prefix, const std::string& source,
                    const std::string& laws_source = "");

// One line on a sweep file for the laws' `source`: "sweep 'paper-table1', tier 'smoke', 3 of 27 classes
// complete, h/s = 1, xi = 23.9, sweep file updated 2026-...Z by sphshear 0.1.0".
std::string describe_sweep(const std::string& sweep_file);

std::string format_analysis_report(const Analysis& analysis, const std::string& source);

}  // namespace sph
