#include "engine/averaging.hpp"

#include <cmath>
#include <limits>
#include <utility>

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

double drift_statistic(const std::vector<double>& series) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const std::size_t n = series.size();
  if (n < 16) return nan;
  const std::vector<double> first(series.begin(), series.begin() + n / 2), second(series.begin() + n / 2, series.end());
  const Estimate a = block_average(first), b = block_average(second);
  const double diff = b.value - a.value;
  const double err = std::hypot(a.stderr_, b.stderr_);
  if (err > 0) return diff / err;
  if (diff == 0) return nan;
  return diff > 0 ? std::numeric_limits<double>::infinity() : -std::numeric_limits<double>::infinity();
}

SeedMean mean_over_seeds(const std::vector<Estimate>& runs) {
  SeedMean out;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  double sum = 0.0, err2 = 0.0, drift = nan;
  std::vector<double> values;
  for (const Estimate& e : runs) {
    if (!std::isfinite(e.value)) continue;
    values.push_back(e.value);
    sum += e.value;
    err2 += e.stderr_ * e.stderr_;
    if (!std::isnan(e.drift) && (std::isnan(drift) || std::fabs(e.drift) > drift)) drift = std::fabs(e.drift);
  }
  out.n = static_cast<int>(values.size());
  out.mean.drift = drift;
  if (out.n == 0) {
    out.mean.value = nan;
    out.mean.stderr_ = nan;
    return out;
  }
  const double n = static_cast<double>(out.n);
  out.mean.value = sum / n;
  if (out.n == 1) {
    out.mean.stderr_ = std::sqrt(err2);
    return out;
  }
  double var = 0.0;
  for (double v : values) var += (v - out.mean.value) * (v - out.mean.value);
  const double sd = std::sqrt(var / (n - 1.0));
  out.mean.stderr_ = std::fmax(sd / std::sqrt(n), std::sqrt(err2) / n);
  const double rms = std::sqrt(err2 / n);
  out.spread = rms > 0 ? sd / rms : (sd > 0 ? std::numeric_limits<double>::infinity() : nan);
  return out;
}

Averager::Averager(const Config& config, const Derived& derived)
    : rate_(config.shear.shear_rate), s_(derived.s), rho0_(config.fluid.rho0), start_(config.shear.pre_strain + 0.5 * config.shear.total_strain) {}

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
  r.S_kin.drift = drift_statistic(s_kin_);
  r.S_pot.drift = drift_statistic(s_pot_);
  r.S_diss.drift = drift_statistic(s_diss_);
  r.S_tot.drift = drift_statistic(s_tot_);
  r.P_tot.drift = drift_statistic(p_tot_);
  r.density_mean.drift = drift_statistic(rho_);
  r.pressure_eos_mean.drift = drift_statistic(p_eos_);
  for (const auto& [name, e] : {std::pair<const char*, const Estimate*>{"S_kin", &r.S_kin}, {"S_pot", &r.S_pot},
                                {"S_diss", &r.S_diss}, {"P_tot", &r.P_tot}, {"density_mean", &r.density_mean}}) {
    if (std::isnan(e->drift)) continue;
    if (std::isnan(r.max_abs_drift) || std::fabs(e->drift) > r.max_abs_drift) {
      r.max_abs_drift = std::fabs(e->drift);
      r.max_drift_quantity = name;
    }
  }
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
    r.I.drift = -r.P_tot.drift;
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
