// The engine's options (EngineOptions, src/engine/engine_options.hpp) from the environment, for the programs
// (src/app/main.cpp, the benchmarks): SPHSHEAR_PAIR_GEOMETRY, SPHSHEAR_ROW_BLOCKS, SPHSHEAR_STEP_LAUNCHES and
// SPHSHEAR_CHECK_EVERY (docs/input.md, "Not an input key"). The library itself never reads the environment
// for them. Unset or empty: the default; another value than those allowed: std::invalid_argument naming the
// variable.
#pragma once

#include <cstdlib>
#include <stdexcept>
#include <string>

#include <fmt/format.h>

#include "engine/engine_options.hpp"

namespace sph {

inline EngineOptions engine_options_from_environment() {
  EngineOptions o;
  auto value = [](const char* name) -> std::string {
    const char* v = std::getenv(name);
    return v ? std::string(v) : std::string();
  };
  // A whole number in [low, high], or -1.
  auto whole = [](const std::string& text, long low, long high) -> long {
    std::size_t used = 0;
    long n = -1;
    try {
      n = std::stol(text, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    return used == text.size() && n >= low && n <= high ? n : -1;
  };
  if (const std::string g = value("SPHSHEAR_PAIR_GEOMETRY"); g == "keep")
    o.pair_geometry = PairGeometry::Keep;
  else if (g == "recompute")
    o.pair_geometry = PairGeometry::Recompute;
  else if (!g.empty() && g != "auto")
    throw std::invalid_argument(fmt::format(
        "SPHSHEAR_PAIR_GEOMETRY = '{}' is not allowed: use auto, keep or recompute (or leave it unset)", g));
  if (const std::string b = value("SPHSHEAR_ROW_BLOCKS"); !b.empty() && b != "auto") {
    o.row_blocks = static_cast<int>(whole(b, 1, 4096));
    if (o.row_blocks < 1)
      throw std::invalid_argument(fmt::format(
          "SPHSHEAR_ROW_BLOCKS = '{}' is not allowed: use auto or a whole number of row blocks from 1 to 4096 "
          "(or leave it unset)", b));
  }
  if (const std::string l = value("SPHSHEAR_STEP_LAUNCHES"); l == "split")
    o.one_launch = false;
  else if (!l.empty() && l != "auto")
    throw std::invalid_argument(
        fmt::format("SPHSHEAR_STEP_LAUNCHES = '{}' is not allowed: use auto or split (or leave it unset)", l));
  if (const std::string c = value("SPHSHEAR_CHECK_EVERY"); !c.empty()) {
    o.check_every = static_cast<int>(whole(c, 1, 1000000));
    if (o.check_every < 1)
      throw std::invalid_argument(fmt::format("SPHSHEAR_CHECK_EVERY = '{}' is not allowed: use a whole number of "
                                              "steps from 1 to 1000000 (or leave it unset)", c));
  }
  return o;
}

}  // namespace sph
