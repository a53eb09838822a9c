// The progress line of a long task on stderr (`--progress auto|lines|none`): on a terminal one live line,
// rewritten in place; elsewhere log lines. A run, an ensemble and a sweep each compose their own text (a sweep
// reads its children's lines: study/sweep_engine.hpp); ProgressLine decides when a line is due, writes it and
// ends it.
#pragma once

#include <chrono>
#include <iosfwd>
#include <string>

namespace sph {

enum class ProgressMode {
  Auto,   // a live line on a terminal, plain log lines otherwise
  Lines,  // plain log lines (about every 10 % and at least every minute)
  None
};

class ProgressLine {
 public:
  // Auto becomes a live line when `out` is std::cerr and stderr is a terminal, log lines otherwise. Log lines
  // begin with `log_prefix` ("[sphshear] "). With `first_at_once` the first line is due at the first due();
  // without, only after an interval or at a new decile, as any later one.
  ProgressLine(ProgressMode mode, std::ostream& out, std::string log_prefix, bool first_at_once);
  ~ProgressLine();  // finish()
  ProgressLine(const ProgressLine&) = delete;
  ProgressLine& operator=(const ProgressLine&) = delete;

  bool live() const { return mode_ == ProgressMode::Auto; }
  bool off() const { return mode_ == ProgressMode::None; }

  // Whether a line is due now: never when off; with `force`; on a live line `live_seconds` after the last one;
  // as log lines `log_seconds` after the last one, or when `percent` (0..100; < 0: none) reaches a decile above
  // the last line's. When it is, that time and decile become the last line's.
  bool due(int percent, double live_seconds, double log_seconds, bool force = false);
  // Seconds from the construction to the last line that was due.
  double elapsed() const { return std::chrono::duration<double>(last_ - start_).count(); }

  // The line: live, a carriage return, `text` and the rest of the terminal line cleared; as a log line,
  // log_prefix + text and a newline.
  void show(const std::string& text);
  // A line of its own, not overwritten by the live line (which it clears): log_prefix + text and a newline.
  void note(const std::string& text);
  // Ends a live line with a newline (nothing when none was shown).
  void finish();

 private:
  using Clock = std::chrono::steady_clock;
  std::ostream& out_;
  ProgressMode mode_ = ProgressMode::Lines;
  std::string log_prefix_;
  Clock::time_point start_, last_;
  int last_decile_ = 0;
  bool shown_live_ = false;
};

}  // namespace sph
