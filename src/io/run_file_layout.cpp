#include "io/run_file_layout.hpp"

#include <cstdio>
#include <stdexcept>

namespace sph {

std::string snapshot_name(std::int64_t step) {
  if (step < 0 || step > 9999999999LL)
    throw std::invalid_argument("snapshot step " + std::to_string(step) + " is outside 0..9999999999");
  char name[16];
  std::snprintf(name, sizeof name, "%010lld", static_cast<long long>(step));
  return name;
}

}  // namespace sph
