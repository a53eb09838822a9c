// The execution spaces the backend-parametrised tests run on. A test that exercises an execution space is a
// typed test over one of these lists, so that its backend is its type parameter: the suite's second run
// (tests/CMakeLists.txt) selects the tests of the threaded backends by that parameter (tests/main.cpp,
// --backend), not by their names.
#pragma once

#include <string>

#include <Kokkos_Core.hpp>
#include <gtest/gtest.h>

#include "backend.hpp"

namespace sph::test {

// Every execution space of the build.
using Backends = ::testing::Types<
#ifdef KOKKOS_ENABLE_OPENMP
    Kokkos::OpenMP,
#endif
#ifdef KOKKOS_ENABLE_CUDA
    Kokkos::Cuda,
#endif
#ifdef KOKKOS_ENABLE_HIP
    sph::HipExecutionSpace,
#endif
    Kokkos::Serial>;

#ifdef KOKKOS_ENABLE_OPENMP
// The threaded host backends: tests of what depends on the thread count (row blocks, member items, the
// emulated device on threads).
using ThreadedBackends = ::testing::Types<Kokkos::OpenMP>;
#endif

struct BackendName {
  template <class T>
  static std::string GetName(int) {
    return T::name();
  }
};

}  // namespace sph::test
