// Time averages of a run over its stationary second half, with standard errors from block averaging.
#pragma once

#include <vector>

#include "config.hpp"
#include "run_record.hpp"

namespace sph {

// Mean of a correlated series and its standard error by block averaging (Flyvbjerg & Petersen 1989):
// the series is coarsened by averaging neighbouring pairs, level after level; at each level with at least
// 8 blocks the naive error sqrt(var/(n_blocks)) is computed, and the largest of them is reported (it grows
// with the block size until blocks are longer than the correlation time, then levels off). With fewer
// than 8 samples the level-0 error is reported; with fewer than 2 it is NaN.
Estimate block_average(const std::vector<double>& series);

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

// Averages the samples with strain >= total_strain/2 (docs/physics.md): S_kind = -sigma^kind_xz,
// S_tot = S_kin + S_pot + S_diss, P_tot = tr(sigma^tot)/3, I = shear_rate s sqrt(rho0 / P_tot) (NaN when
// P_tot <= 0), each with its standard error (that of I propagated from P_tot).
Results compute_results(const std::vector<Sample>& samples, const Config& config, const Derived& derived);

}  // namespace sph
