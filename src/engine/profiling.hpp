// Profiling regions that work with Kokkos 3.4 (no ScopedRegion there) and 4.x.
#pragma once

#include <string>

#include <Kokkos_Core.hpp>

namespace sph {

class ProfilingRegion {
 public:
  explicit ProfilingRegion(const std::string& name) { Kokkos::Profiling::pushRegion(name); }
  ~ProfilingRegion() { Kokkos::Profiling::popRegion(); }
  ProfilingRegion(const ProfilingRegion&) = delete;
  ProfilingRegion& operator=(const ProfilingRegion&) = delete;
};

}  // namespace sph
