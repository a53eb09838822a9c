// Time averages of a run over its stationary second half, with standard errors from block averaging.
#pragma once

#include <limits>
#include <vector>

#include "io/config.hpp"
#include "io/run_record.hpp"

namespace sph {

// Mean of a correlated series and its standard error by block averaging (Flyvbjerg & Petersen 1989):
// the series is coarsened by averaging neighbouring pairs, level after level; at each level with at least
// 8 blocks the naive error sqrt(var/(n_blocks)) is computed, and the largest of them is reported (it grows
// with the block size until blocks are longer than the correlation time, then levels off). With fewer
// than 8 samples the level-0 error is reported; with fewer than 2 it is NaN.
Estimate block_average(const std::vector<double>& series);

// The drift of a series (Estimate::drift): the difference of the block averages of its second and first halves
// in units of their combined standard error. NaN with fewer than 16 samples, or when both halves have a zero
// standard error and equal means (a constant series); +-Inf when they differ with zero errors.
double drift_statistic(const std::vector<double>& series);

// The mean over independent runs of one case that differ only in their initial state (packing.seed): the seed
// ensemble of a sweep class. Runs with a non-finite value are left out (n counts the others). With n >= 2 the
// standard error is the larger of the standard error of the mean over seeds, sd/sqrt(n) (sd the sample
// standard deviation, n - 1 in its denominator), and the within-run error of the mean, sqrt(sum e_k^2)/n: the
// spread between seeds contains the within-run noise, so for many seeds sd/sqrt(n) alone is right, but with
// few seeds sd is itself uncertain (it can come out small by chance), and the within-run errors bound the
// error from below. With n = 1 it is the run's own error. `spread` is sd / rms(e_k): about 1 when the seeds
// differ by their time-averaging noise only, well above 1 when the state depends on its start (NaN for n < 2).
// The drift is the largest |drift| of the runs.
struct SeedMean {
  Estimate mean;
  double spread = std::numeric_limits<double>::quiet_NaN();
  int n = 0;
};
SeedMean mean_over_seeds(const std::vector<Estimate>& runs);

// Accumulates samples one by one, keeping only what the averages need (seven scalars per sample of the
// averaging window and running sums of the tensors), so that long runs do not hold their time series.
class Averager {
 public:
  Averager(const Config& config, const Derived& derived);
  void add(const Sample& sample);
  Results results() const;

 private:
  double rate_, s_, rho0_, start_;
  std::vector<double> s_kin_, s_pot_, s_diss_, s_tot_, p_tot_, rho_, p_eos_;
  Tensor kin_{}, pot_{}, diss_{};
};

// Averages the samples with strain >= pre_strain + total_strain/2 (docs/physics.md): S_kind = -sigma^kind_xz,
// S_tot = S_kin + S_pot + S_diss, P_tot = tr(sigma^tot)/3, I = shear_rate s sqrt(rho0 / P_tot) (NaN when
// P_tot <= 0), each with its standard error (that of I propagated from P_tot) and its drift (that of I is
// minus the drift of P_tot, since I falls as P_tot grows).
Results compute_results(const std::vector<Sample>& samples, const Config& config, const Derived& derived);

}  // namespace sph
