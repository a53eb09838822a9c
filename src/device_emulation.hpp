// The emulated device of the tests: a memory space of the host's memory that the engine treats as a device's
// (Ensemble<Kokkos::Serial, EmulatedDeviceSpace>, and Ensemble<Kokkos::OpenMP, EmulatedDeviceSpaceOpenMP> on a
// threaded build). Its fields and lists then take the devices' layout (LayoutLeft), and the engine the devices'
// paths: full lists, or half lists with the atomic scatter; pair vectors recomputed in the force pass; the
// single pair loops instead of the host's vectorised rows; no step in one launch; team reductions for several
// members. So those paths, which a CPU build never takes, are run and checked against the host's on a machine
// without a GPU (tests/test_device_paths.cpp); on OpenMP with several threads the atomic scatter also races as
// on a device. What it cannot show is what only a GPU does: device memory, the device compilers' code, warps.
// The build has it where the tests are built for a host backend with Serial (SPHSHEAR_DEVICE_EMULATION).
#pragma once

#include <type_traits>

#include <Kokkos_Core.hpp>

#if defined(SPHSHEAR_DEVICE_EMULATION) && defined(KOKKOS_ENABLE_SERIAL)
#define SPHSHEAR_HAS_DEVICE_EMULATION 1

namespace sph {

template <class ExecutionSpace>
struct EmulatedDeviceName {
  static constexpr const char* get_name() {
    return std::is_same<ExecutionSpace, Kokkos::Serial>::value ? "sphshear::EmulatedDeviceSpace(Serial)"
                                                              : "sphshear::EmulatedDeviceSpace(threads)";
  }
};
// The emulated device whose kernels run on ExecutionSpace (a host backend).
template <class ExecutionSpace>
using EmulatedDeviceSpaceOn =
    Kokkos::Experimental::LogicalMemorySpace<Kokkos::HostSpace, ExecutionSpace, EmulatedDeviceName<ExecutionSpace>,
                                             Kokkos::Experimental::LogicalSpaceSharesAccess::shared_access>;
using EmulatedDeviceSpace = EmulatedDeviceSpaceOn<Kokkos::Serial>;
#ifdef KOKKOS_ENABLE_OPENMP
using EmulatedDeviceSpaceOpenMP = EmulatedDeviceSpaceOn<Kokkos::OpenMP>;
#endif

}  // namespace sph

// Kokkos 3.4 declares the access between AnonymousSpace and any space, and between a logical space and any
// space, with partial specialisations that are both as specific for the pair (AnonymousSpace, logical
// space), which a deep copy between Views of different layouts asks for. These more specific ones settle it
// as AnonymousSpace's own do: assignable, accessible and deep-copyable both ways.
namespace Kokkos {
namespace Impl {
template <class ExecutionSpace>
struct MemorySpaceAccess<Kokkos::AnonymousSpace, sph::EmulatedDeviceSpaceOn<ExecutionSpace>> {
  enum : bool { assignable = true };
  enum : bool { accessible = true };
  enum : bool { deepcopy = true };
};
template <class ExecutionSpace>
struct MemorySpaceAccess<sph::EmulatedDeviceSpaceOn<ExecutionSpace>, Kokkos::AnonymousSpace> {
  enum : bool { assignable = true };
  enum : bool { accessible = true };
  enum : bool { deepcopy = true };
};
}  // namespace Impl
}  // namespace Kokkos
#endif
