// The execution spaces every backend-parametrised test runs on, with readable names (.../Serial.Test,
// .../OpenMP.Test) so ctest can select the threaded backends by name.
#pragma once

#include <string>

#include <Kokkos_Core.hpp>
#include <gtest/gtest.h>

namespace sph::test {

using Backends = ::testing::Types<
#ifdef KOKKOS_ENABLE_OPENMP
    Kokkos::OpenMP,
#endif
#ifdef KOKKOS_ENABLE_CUDA
    Kokkos::Cuda,
#endif
    Kokkos::Serial>;

struct BackendName {
  template <class T>
  static std::string GetName(int) {
    return T::name();
  }
};

}  // namespace sph::test
