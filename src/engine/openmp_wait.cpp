#include "engine/openmp_wait.hpp"

#include <cstdlib>
#include <string>

#include <unistd.h>

#include <Kokkos_Core.hpp>
#include <fmt/format.h>

namespace sph {

namespace {

// GCC's OpenMP runtime: the one that reads GOMP_SPINCOUNT (clang's libomp reads KMP_BLOCKTIME instead).
constexpr bool kLibgomp =
#if defined(KOKKOS_ENABLE_OPENMP) && defined(_OPENMP) && defined(__GNUC__) && !defined(__clang__) && \
    !defined(__INTEL_LLVM_COMPILER)
    true;
#else
    false;
#endif

}  // namespace

bool short_spin_waits_apply() {
  return kLibgomp && std::getenv("OMP_WAIT_POLICY") == nullptr && std::getenv("GOMP_SPINCOUNT") == nullptr;
}

void restart_with_short_spin_waits(char** argv) {
  if (!short_spin_waits_apply() || argv == nullptr || argv[0] == nullptr) return;
  if (::setenv("GOMP_SPINCOUNT", std::to_string(kShortSpinCount).c_str(), 1) != 0) return;
  ::execv("/proc/self/exe", argv);
  // Not executed again (no /proc, say): this process goes on with libgomp's default, and GOMP_SPINCOUNT stays
  // set for the processes it starts.
}

std::string openmp_wait_description() {
#if defined(KOKKOS_ENABLE_OPENMP)
  if (const char* policy = std::getenv("OMP_WAIT_POLICY")) {
    const char* spin = std::getenv("GOMP_SPINCOUNT");
    return spin ? fmt::format("OMP_WAIT_POLICY={}, GOMP_SPINCOUNT={}", policy, spin)
                : fmt::format("OMP_WAIT_POLICY={}", policy);
  }
  if (const char* spin = std::getenv("GOMP_SPINCOUNT")) return fmt::format("GOMP_SPINCOUNT={}", spin);
  return kLibgomp ? "libgomp default (300 000 spins)" : "the OpenMP runtime's default";
#else
  return "no OpenMP backend";
#endif
}

}  // namespace sph
