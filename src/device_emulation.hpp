// The emulated device of the tests: a memory space of the host's memory that the engine treats as a device's
// (Ensemble<Kokkos::Serial, EmulatedDeviceSpace>). Its fields and lists then take the devices' layout
// (LayoutLeft), and the engine the devices' paths: full lists, or half lists with the atomic scatter; pair
// vectors recomputed in the force pass; the single pair loops instead of the host's vectorised rows; no step in
// one launch; team reductions for several members. So those paths, which a CPU build never takes, are run and
// checked against the host's on a machine without a GPU (tests/test_device_paths.cpp). What it cannot show is
// what only a GPU does: concurrency within a launch, device memory, the device compilers' code. The build has
// it where the tests are built for a host backend with Serial (SPHSHEAR_DEVICE_EMULATION).
#pragma once

#include <Kokkos_Core.hpp>

#if defined(SPHSHEAR_DEVICE_EMULATION) && defined(KOKKOS_ENABLE_SERIAL)
#define SPHSHEAR_HAS_DEVICE_EMULATION 1

namespace sph {

struct EmulatedDeviceName {
  static constexpr const char* get_name() { return "sphshear::EmulatedDeviceSpace"; }
};
using EmulatedDeviceSpace =
    Kokkos::Experimental::LogicalMemorySpace<Kokkos::HostSpace, Kokkos::Serial, EmulatedDeviceName,
                                             Kokkos::Experimental::LogicalSpaceSharesAccess::shared_access>;

}  // namespace sph

// Kokkos 3.4 declares the access between AnonymousSpace and any space, and between a logical space and any
// space, with partial specialisations that are both as specific for the pair (AnonymousSpace, logical
// space), which a deep copy between Views of different layouts asks for. These full specialisations settle it
// as AnonymousSpace's own do: assignable, accessible and deep-copyable both ways.
namespace Kokkos {
namespace Impl {
template <>
struct MemorySpaceAccess<Kokkos::AnonymousSpace, sph::EmulatedDeviceSpace> {
  enum : bool { assignable = true };
  enum : bool { accessible = true };
  enum : bool { deepcopy = true };
};
template <>
struct MemorySpaceAccess<sph::EmulatedDeviceSpace, Kokkos::AnonymousSpace> {
  enum : bool { assignable = true };
  enum : bool { accessible = true };
  enum : bool { deepcopy = true };
};
}  // namespace Impl
}  // namespace Kokkos
#endif
