// The Kokkos backends of a build, in one place: the name of the HIP execution space (Kokkos 4 moved it out of
// Kokkos::Experimental), whether a memory space is the host's own (which picks the host's code paths: half
// lists, a copy of the scatter per thread, the vectorised rows, LayoutRight), and the list of execution spaces
// the library is instantiated for (SPHSHEAR_FOR_EACH_EXECUTION_SPACE).
#pragma once

#include <type_traits>

#include <Kokkos_Core.hpp>

namespace sph {

#ifdef KOKKOS_ENABLE_HIP
#if KOKKOS_VERSION >= 40000
using HipExecutionSpace = Kokkos::HIP;
#else
using HipExecutionSpace = Kokkos::Experimental::HIP;
#endif
#endif

// Whether memory space M is the host's own (not a device's, nor the tests' emulated device,
// src/engine/device_emulation.hpp).
template <class M>
inline constexpr bool kHostMemory = std::is_same<M, Kokkos::HostSpace>::value;

}  // namespace sph

// SPHSHEAR_FOR_EACH_EXECUTION_SPACE(X) expands to X(space) for every execution space of the build: the
// explicit instantiations of the engine, the run driver and the structure measurement.
#ifdef KOKKOS_ENABLE_SERIAL
#define SPHSHEAR_IF_SERIAL(X) X(Kokkos::Serial)
#else
#define SPHSHEAR_IF_SERIAL(X)
#endif
#ifdef KOKKOS_ENABLE_OPENMP
#define SPHSHEAR_IF_OPENMP(X) X(Kokkos::OpenMP)
#else
#define SPHSHEAR_IF_OPENMP(X)
#endif
#ifdef KOKKOS_ENABLE_CUDA
#define SPHSHEAR_IF_CUDA(X) X(Kokkos::Cuda)
#else
#define SPHSHEAR_IF_CUDA(X)
#endif
#ifdef KOKKOS_ENABLE_HIP
#define SPHSHEAR_IF_HIP(X) X(sph::HipExecutionSpace)
#else
#define SPHSHEAR_IF_HIP(X)
#endif
#define SPHSHEAR_FOR_EACH_EXECUTION_SPACE(X) SPHSHEAR_IF_SERIAL(X) SPHSHEAR_IF_OPENMP(X) SPHSHEAR_IF_CUDA(X) SPHSHEAR_IF_HIP(X)
