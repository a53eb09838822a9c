// The execution space this build runs on (SPHSHEAR_BACKEND, CMakeLists.txt): the one that the *_default
// entry points (run_case_default, measure_structure without a space, ...) use.
#pragma once

#include <Kokkos_Core.hpp>

#include "backend.hpp"
#include "sphshear_config.hpp"  // SPHSHEAR_BACKEND_*

namespace sph {

#if defined(SPHSHEAR_BACKEND_CUDA)
using BuildExecutionSpace = Kokkos::Cuda;
#elif defined(SPHSHEAR_BACKEND_HIP)
using BuildExecutionSpace = HipExecutionSpace;
#elif defined(SPHSHEAR_BACKEND_SERIAL)
using BuildExecutionSpace = Kokkos::Serial;
#else
using BuildExecutionSpace = Kokkos::OpenMP;
#endif

}  // namespace sph
