#include "io/progress.hpp"

#include <iostream>
#include <utility>

#include <unistd.h>

namespace sph {

ProgressLine::ProgressLine(ProgressMode mode, std::ostream& out, std::string log_prefix, bool first_at_once)
    : out_(out), log_prefix_(std::move(log_prefix)), start_(Clock::now()),
      last_(first_at_once ? start_ - std::chrono::hours(1) : start_) {
  if (mode == ProgressMode::Auto && !(isatty(STDERR_FILENO) && &out == &std::cerr)) mode = ProgressMode::Lines;
  mode_ = mode;
}

ProgressLine::~ProgressLine() { finish(); }

bool ProgressLine::due(int percent, double live_seconds, double log_seconds, bool force) {
  if (mode_ == ProgressMode::None) return false;
  const auto now = Clock::now();
  const double since = std::chrono::duration<double>(now - last_).count();
  const bool show = force || (mode_ == ProgressMode::Auto
                                  ? since >= live_seconds
                                  : ((percent >= 0 && percent / 10 > last_decile_) || since >= log_seconds));
  if (!show) return false;
  last_ = now;
  if (percent >= 0) last_decile_ = percent / 10;
  return true;
}

void ProgressLine::show(const std::string& text) {
  if (mode_ == ProgressMode::Auto) {
    out_ << '\r' << text << "\033[K" << std::flush;
    shown_live_ = true;
  } else {
    out_ << log_prefix_ << text << '\n' << std::flush;
  }
}

void ProgressLine::note(const std::string& text) {
  if (mode_ == ProgressMode::None) return;
  if (shown_live_) out_ << '\r' << "\033[K";
  out_ << log_prefix_ << text << '\n' << std::flush;
}

void ProgressLine::finish() {
  if (shown_live_) out_ << '\n' << std::flush;
  shown_live_ = false;
}

}  // namespace sph
