// Small host-side helpers for messages and file attributes: the UTC time stamp, the Kokkos version as
// text, durations as "1h05m".
#pragma once

#include <cmath>
#include <ctime>
#include <string>

#include <Kokkos_Core.hpp>
#include <fmt/format.h>

#include "io/provenance.hpp"  // utc_now

namespace sph {

// "3.4.1" from KOKKOS_VERSION = 30401.
inline std::string kokkos_version_string() {
  return fmt::format("{}.{}.{}", KOKKOS_VERSION / 10000, KOKKOS_VERSION / 100 % 100, KOKKOS_VERSION % 100);
}

// "42s", "3m07s", "2h43m", "1d10h"; "?" for a negative or non-finite time.
inline std::string format_duration(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "?";
  const long s = std::lround(seconds);
  if (s < 60) return fmt::format("{}s", s);
  if (s < 3600) return fmt::format("{}m{:02d}s", s / 60, s % 60);
  if (s < 86400) return fmt::format("{}h{:02d}m", s / 3600, (s % 3600) / 60);
  return fmt::format("{}d{:02d}h", s / 86400, (s % 86400) / 3600);
}

}  // namespace sph
