#include "averaging.hpp"

#include <cmath>
#include <limits>

namespace sph {

Estimate block_average(const std::vector<double>& series) {
  Estimate out;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const std::size_t n = series.size();
  if (n == 0) {
    out.value = nan;
    out.stderr_ = nan;
    return out;
  }
  double sum = 0.0;
  for (double x : series) sum += x;
  out.value = sum / static_cast<double>(n);
  if (n < 2) {
    out.stderr_ = nan;
    return out;
  }
  auto naive_error = [](const std::vector<double>& b) {
    double m = 0.0;
    for (double x : b) m += x;
    m /= static_cast<double>(b.size());
    double var = 0.0;
    for (double x : b) var += (x - m) * (x - m);
    var /= static_cast<double>(b.size() - 1);
    return std::sqrt(var / static_cast<double>(b.size()));
  };
  std::vector<double> blocks = series;
  double best = naive_error(blocks);
  while (blocks.size() >= 16) {
    std::vector<double> next(blocks.size() / 2);
    for (std::size_t k = 0; k < next.size(); ++k) next[k] = 0.5 * (blocks[2 * k] + blocks[2 * k + 1]);
    blocks.swap(next);
    best = std::fmax(best, naive_error(blocks));
  }
  out.stderr_ = best;
  return out;
}

Averager::Averager(const Config& config, const Derived& derived)
    : rate_(config.shear.shear_rate), s_(derived.s), rho0_(config.fluid.rho0), start_(0.5 * config.shear.total_strain) {}

void Averager::add(const Sample& s) {
  // A small tolerance so that the sample at exactly half the strain counts despite round-off in strain.
  if (s.strain < start_ * (1.0 - 1e-12)) return;
  constexpr int xz = 0 * 3 + 2;
  const double k = -s.stress_kinetic[xz], p = -s.stress_potential[xz], d = -s.stress_dissipative[xz];
  s_kin_.push_back(k);
  s_pot_.push_back(p);
  s_diss_.push_back(d);
  s_tot_.push_back(k + p + d);
  double trace = 0.0;
  for (int a = 0; a < 3; ++a) trace += s.stress_kinetic[4 * a] + s.stress_potential[4 * a] + s.stress_dissipative[4 * a];
  p_tot_.push_back(trace / 3.0);
  rho_.push_back(s.density_mean);
  p_eos_.push_back(s.pressure_eos_mean);
  for (int c = 0; c < 9; ++c) {
    kin_[c] += s.stress_kinetic[c];
    pot_[c] += s.stress_potential[c];
    diss_[c] += s.stress_dissipative[c];
  }
}

Results Averager::results() const {
  Results r;
  r.averaging_start_strain = start_;
  r.n_samples_averaged = static_cast<std::int64_t>(s_kin_.size());
  r.S_kin = block_average(s_kin_);
  r.S_pot = block_average(s_pot_);
  r.S_diss = block_average(s_diss_);
  r.S_tot = block_average(s_tot_);
  r.P_tot = block_average(p_tot_);
  r.density_mean = block_average(rho_);
  r.pressure_eos_mean = block_average(p_eos_);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inv_n = s_kin_.empty() ? nan : 1.0 / static_cast<double>(s_kin_.size());
  for (int c = 0; c < 9; ++c) {
    r.stress_kinetic_mean[c] = kin_[c] * inv_n;
    r.stress_potential_mean[c] = pot_[c] * inv_n;
    r.stress_dissipative_mean[c] = diss_[c] * inv_n;
  }
  if (r.P_tot.value > 0.0) {
    r.I.value = rate_ * s_ * std::sqrt(rho0_ / r.P_tot.value);
    r.I.stderr_ = 0.5 * r.I.value * r.P_tot.stderr_ / r.P_tot.value;  // I ~ P^(-1/2)
  } else {
    r.I.value = nan;
    r.I.stderr_ = nan;
  }
  return r;
}

Results compute_results(const std::vector<Sample>& samples, const Config& config, const Derived& derived) {
  Averager averager(config, derived);
  for (const Sample& s : samples) averager.add(s);
  return averager.results();
}

}  // namespace sph
