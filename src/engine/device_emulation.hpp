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

#include <cstddef>
#include <type_traits>

#include <Kokkos_Core.hpp>
#if KOKKOS_VERSION >= 40000 && defined(SPHSHEAR_DEVICE_EMULATION) && defined(KOKKOS_ENABLE_SERIAL)
// The definitions of Kokkos' common allocation records (SharedAllocationRecordCommon), which a memory space of
// one's own instantiates; an implementation header, which Kokkos 4 lets only its own headers include.
#ifndef KOKKOS_IMPL_PUBLIC_INCLUDE
#define KOKKOS_IMPL_PUBLIC_INCLUDE
#define SPHSHEAR_UNDEF_KOKKOS_IMPL_PUBLIC_INCLUDE
#endif
#include <impl/Kokkos_SharedAlloc_timpl.hpp>
#ifdef SPHSHEAR_UNDEF_KOKKOS_IMPL_PUBLIC_INCLUDE
#undef KOKKOS_IMPL_PUBLIC_INCLUDE
#undef SPHSHEAR_UNDEF_KOKKOS_IMPL_PUBLIC_INCLUDE
#endif
#endif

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
#if KOKKOS_VERSION >= 40000
// Kokkos 4 has no logical memory spaces: the emulated device is a memory space of its own, whose memory is the
// host's (HostSpace allocates it, under this space's name for Kokkos' tools) and whose default execution
// space is ExecutionSpace. Kokkos' host execution spaces reach it, host and device Views of it are distinct
// types, and deep copies between it and HostSpace are Kokkos' host copies.
template <class ExecutionSpace>
class EmulatedDeviceSpaceOn {
 public:
  using memory_space = EmulatedDeviceSpaceOn;
  using execution_space = ExecutionSpace;
  using device_type = Kokkos::Device<execution_space, memory_space>;
  using size_type = std::size_t;

  static constexpr const char* name() { return EmulatedDeviceName<ExecutionSpace>::get_name(); }

  void* allocate(const std::size_t bytes) const { return allocate(name(), bytes); }
  template <class E>
  void* allocate(const E&, const std::size_t bytes) const { return allocate(name(), bytes); }
  template <class E>
  void* allocate(const E&, const char* label, const std::size_t bytes, const std::size_t logical = 0) const {
    return allocate(label, bytes, logical);
  }
  void* allocate(const char* label, const std::size_t bytes, const std::size_t logical = 0) const {
    return Kokkos::HostSpace().impl_allocate(label, bytes, logical, Kokkos::Tools::make_space_handle(name()));
  }
  void deallocate(void* const ptr, const std::size_t bytes) const { deallocate(name(), ptr, bytes); }
  void deallocate(const char* label, void* const ptr, const std::size_t bytes, const std::size_t logical = 0) const {
    Kokkos::HostSpace().impl_deallocate(label, ptr, bytes, logical, Kokkos::Tools::make_space_handle(name()));
  }
};
#else
// Kokkos 3.4: a logical memory space of HostSpace.
template <class ExecutionSpace>
using EmulatedDeviceSpaceOn =
    Kokkos::Experimental::LogicalMemorySpace<Kokkos::HostSpace, ExecutionSpace, EmulatedDeviceName<ExecutionSpace>,
                                             Kokkos::Experimental::LogicalSpaceSharesAccess::shared_access>;
#endif
using EmulatedDeviceSpace = EmulatedDeviceSpaceOn<Kokkos::Serial>;
#ifdef KOKKOS_ENABLE_OPENMP
using EmulatedDeviceSpaceOpenMP = EmulatedDeviceSpaceOn<Kokkos::OpenMP>;
#endif

}  // namespace sph

namespace Kokkos {
namespace Impl {
#if KOKKOS_VERSION >= 40000
// What Kokkos asks of a memory space besides the class: its allocation records (Kokkos' common ones for
// host-accessible spaces), its access to and from HostSpace (reachable, not assignable), and its deep copies
// (the host's).
template <class ExecutionSpace>
class SharedAllocationRecord<sph::EmulatedDeviceSpaceOn<ExecutionSpace>, void>
    : public SharedAllocationRecordCommon<sph::EmulatedDeviceSpaceOn<ExecutionSpace>> {
  using SharedAllocationRecordCommon<sph::EmulatedDeviceSpaceOn<ExecutionSpace>>::SharedAllocationRecordCommon;
};
template <class ExecutionSpace>
struct MemorySpaceAccess<Kokkos::HostSpace, sph::EmulatedDeviceSpaceOn<ExecutionSpace>> {
  enum : bool { assignable = false };
  enum : bool { accessible = true };
  enum : bool { deepcopy = true };
};
template <class ExecutionSpace>
struct MemorySpaceAccess<sph::EmulatedDeviceSpaceOn<ExecutionSpace>, Kokkos::HostSpace> {
  enum : bool { assignable = false };
  enum : bool { accessible = true };
  enum : bool { deepcopy = true };
};
template <class S, class Exec>
struct EmulatedDeviceCopy {
  EmulatedDeviceCopy(void* dst, const void* src, std::size_t n) {
    DeepCopy<Kokkos::HostSpace, Kokkos::HostSpace, Exec>(dst, src, n);
  }
  EmulatedDeviceCopy(const Exec& exec, void* dst, const void* src, std::size_t n) {
    DeepCopy<Kokkos::HostSpace, Kokkos::HostSpace, Exec>(exec, dst, src, n);
  }
};
template <class S, class Exec>
struct DeepCopy<sph::EmulatedDeviceSpaceOn<S>, sph::EmulatedDeviceSpaceOn<S>, Exec> : EmulatedDeviceCopy<S, Exec> {
  using EmulatedDeviceCopy<S, Exec>::EmulatedDeviceCopy;
};
template <class S, class Exec>
struct DeepCopy<sph::EmulatedDeviceSpaceOn<S>, Kokkos::HostSpace, Exec> : EmulatedDeviceCopy<S, Exec> {
  using EmulatedDeviceCopy<S, Exec>::EmulatedDeviceCopy;
};
template <class S, class Exec>
struct DeepCopy<Kokkos::HostSpace, sph::EmulatedDeviceSpaceOn<S>, Exec> : EmulatedDeviceCopy<S, Exec> {
  using EmulatedDeviceCopy<S, Exec>::EmulatedDeviceCopy;
};
#else
// Kokkos 3.4 declares the access between AnonymousSpace and any space, and between a logical space and any
// space, with partial specialisations that are both as specific for the pair (AnonymousSpace, logical
// space), which a deep copy between Views of different layouts asks for. These more specific ones settle it
// as AnonymousSpace's own do: assignable, accessible and deep-copyable both ways.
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
#endif
}  // namespace Impl
}  // namespace Kokkos
#endif
