cmake_minimum_required(VERSION 3.21)
project(sphshear VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(SPHSHEAR_BACKEND "OpenMP" CACHE STRING "Kokkos execution space the code runs on: OpenMP, Serial, Cuda or HIP")
set_property(CACHE SPHSHEAR_BACKEND PROPERTY STRINGS OpenMP Serial Cuda HIP)
option(SPHSHEAR_ENABLE_TESTS "Build the GoogleTest suite" ON)
option(SPHSHEAR_ENABLE_BENCHMARKS "Build the benchmarks in perf/" ON)
option(SPHSHEAR_SANITIZE "Build with address and undefined-behaviour sanitizers" OFF)
# MPI for sweeps over ranks (`mpirun -np R sphshear sweep FILE`, src/study/sweep_comm.hpp): AUTO uses an MPI
# that CMake finds, ON requires one, OFF builds without.
set(SPHSHEAR_ENABLE_MPI "AUTO" CACHE STRING "MPI for sweeps over ranks: AUTO, ON or OFF")
set_property(CACHE SPHSHEAR_ENABLE_MPI PROPERTY STRINGS AUTO ON OFF)
# Instruction set of the host code (gcc/clang -march). "native", the default on host backends, is the
# machine that builds: set it to the compute nodes' (e.g. x86-64-v3, znver4, sapphirerapids) when they
# differ, or to an empty string for the compiler's baseline. With AVX2 or wider the host pair loops are
# vectorised (kernels/row_chunks.hpp); results are the same bits for every choice (-ffp-contract=off below).
if(SPHSHEAR_BACKEND STREQUAL "OpenMP" OR SPHSHEAR_BACKEND STREQUAL "Serial")
  set(SPHSHEAR_ARCH_DEFAULT "native")
else()
  set(SPHSHEAR_ARCH_DEFAULT "")
endif()
set(SPHSHEAR_ARCH "${SPHSHEAR_ARCH_DEFAULT}" CACHE STRING
    "Host instruction set, passed as -march= (native: the building machine; empty: the compiler's baseline)")

# ---- Kokkos ---------------------------------------------------------------------------------------
# scripts/setup.sh builds Kokkos 3.4.1 (OpenMP + Serial) into one of these prefixes; Kokkos_ROOT wins.
set(_sphshear_kokkos_hints
    /opt/sphshear-deps/kokkos-3.4.1-openmp
    $ENV{HOME}/.cache/sphshear-deps/kokkos-3.4.1-openmp)
if(DEFINED ENV{SPHSHEAR_DEPS})
  list(PREPEND _sphshear_kokkos_hints $ENV{SPHSHEAR_DEPS}/kokkos-3.4.1-openmp)
endif()
find_package(Kokkos REQUIRED HINTS ${_sphshear_kokkos_hints})
if(Kokkos_DIR MATCHES "^/usr/lib" OR Kokkos_DIR MATCHES "^/usr/share")
  message(FATAL_ERROR
    "Found Kokkos in ${Kokkos_DIR}: this is the system package (Debian's libtrilinos-kokkos-dev is "
    "Serial-only with a broken include path). Run scripts/setup.sh, or pass -DKokkos_ROOT=<your Kokkos install>.")
endif()
string(TOUPPER "${SPHSHEAR_BACKEND}" _backend_upper)
if(NOT _backend_upper MATCHES "^(OPENMP|SERIAL|CUDA|HIP)$")
  message(FATAL_ERROR "SPHSHEAR_BACKEND='${SPHSHEAR_BACKEND}' is not one of OpenMP, Serial, Cuda, HIP")
endif()
if(NOT "${_backend_upper}" IN_LIST Kokkos_DEVICES)
  message(FATAL_ERROR
    "SPHSHEAR_BACKEND=${SPHSHEAR_BACKEND} but the Kokkos found in ${Kokkos_DIR} (version ${Kokkos_VERSION}) "
    "enables only: ${Kokkos_DEVICES}. Point Kokkos_ROOT at a Kokkos built with ${SPHSHEAR_BACKEND}.")
endif()
if(NOT "SERIAL" IN_LIST Kokkos_DEVICES)
  message(FATAL_ERROR "the Kokkos found in ${Kokkos_DIR} lacks the Serial backend (enabled: ${Kokkos_DEVICES}); "
                      "sphshear uses Serial for host-side reference work and tests")
endif()
message(STATUS "sphshear: Kokkos ${Kokkos_VERSION} from ${Kokkos_DIR}, devices ${Kokkos_DEVICES}, backend ${SPHSHEAR_BACKEND}")
# Kokkos Kernels must come from the same install as Kokkos (mixing installs breaks the link): look next to
# the Kokkos found above first, so a Kokkos_ROOT for a GPU build never picks up the cached 3.4.1 OpenMP one.
find_package(KokkosKernels REQUIRED HINTS ${Kokkos_DIR}/../../.. ${_sphshear_kokkos_hints})
message(STATUS "sphshear: Kokkos Kernels ${KokkosKernels_VERSION} from ${KokkosKernels_DIR}")

# ---- Other dependencies (Debian packages) ---------------------------------------------------------
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(PkgConfig REQUIRED)
find_package(fmt REQUIRED)
find_package(CLI11 CONFIG QUIET)
if(NOT CLI11_FOUND)
  find_path(CLI11_INCLUDE_DIR CLI/CLI.hpp REQUIRED)
  add_library(CLI11::CLI11 INTERFACE IMPORTED)
  target_include_directories(CLI11::CLI11 INTERFACE ${CLI11_INCLUDE_DIR})
endif()
find_package(tomlplusplus CONFIG QUIET)
if(NOT tomlplusplus_FOUND)
  pkg_check_modules(TOMLPP REQUIRED IMPORTED_TARGET tomlplusplus)
  add_library(tomlplusplus::tomlplusplus ALIAS PkgConfig::TOMLPP)
endif()

# ---- Warnings and sanitizers ----------------------------------------------------------------------
add_library(sphshear_options INTERFACE)
target_compile_options(sphshear_options INTERFACE
  $<$<COMPILE_LANG_AND_ID:CXX,GNU,Clang>:-Wall -Wextra>)
# sqrt without the errno branch (and a libm call for negative input) in the pair loops; the code never reads
# errno, and the results are the same bits (sqrt is correctly rounded either way).
target_compile_options(sphshear_options INTERFACE $<$<COMPILE_LANG_AND_ID:CXX,GNU,Clang>:-fno-math-errno>)
# Floating-point exceptions are never trapped or tested: without this, gcc may not vectorise the host pair
# loops (kernels/row_chunks.hpp), because turning the minimum image's conditional subtractions into
# selects evaluates a subtraction the branch would skip. Values are unchanged (the same IEEE operations,
# no reassociation, no contraction beyond the default); clang does the same by default.
target_compile_options(sphshear_options INTERFACE $<$<COMPILE_LANG_AND_ID:CXX,GNU,Clang>:-fno-trapping-math>)
# No fused multiply-adds that the source does not write: a contraction rounds once where the source rounds
# twice, so with it the results would depend on the instruction set (SPHSHEAR_ARCH) and on which loops the
# compiler vectorises. Without it every -march gives the same bits.
target_compile_options(sphshear_options INTERFACE $<$<COMPILE_LANG_AND_ID:CXX,GNU,Clang>:-ffp-contract=off>)
if(NOT SPHSHEAR_ARCH STREQUAL "")
  include(CheckCXXCompilerFlag)
  check_cxx_compiler_flag("-march=${SPHSHEAR_ARCH}" SPHSHEAR_ARCH_SUPPORTED_${SPHSHEAR_ARCH})
  if(NOT SPHSHEAR_ARCH_SUPPORTED_${SPHSHEAR_ARCH})
    message(FATAL_ERROR "SPHSHEAR_ARCH=${SPHSHEAR_ARCH}: the compiler ${CMAKE_CXX_COMPILER} does not accept "
                        "-march=${SPHSHEAR_ARCH} (use a -march value it knows, or -DSPHSHEAR_ARCH= for its baseline)")
  endif()
  target_compile_options(sphshear_options INTERFACE "-march=${SPHSHEAR_ARCH}")
endif()
if(SPHSHEAR_ARCH STREQUAL "")
  message(STATUS "sphshear: host instruction set: the compiler's baseline (SPHSHEAR_ARCH is empty)")
else()
  message(STATUS "sphshear: host instruction set -march=${SPHSHEAR_ARCH} (SPHSHEAR_ARCH)")
endif()
if(SPHSHEAR_SANITIZE)
  target_compile_options(sphshear_options INTERFACE -fsanitize=address,undefined -fno-omit-frame-pointer)
  target_link_options(sphshear_options INTERFACE -fsanitize=address,undefined)
endif()

# ---- Generated headers: build configuration, the embedded default input and the reference laws -----
file(READ ${CMAKE_CURRENT_SOURCE_DIR}/inputs/default.toml SPHSHEAR_DEFAULT_TOML)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/inputs/default.toml)
configure_file(cmake/sphshear_config.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/generated/sphshear_config.hpp @ONLY)
# A header of its own (only src/laws/scaling_laws.cpp includes it), so new reference laws rebuild one file.
file(READ ${CMAKE_CURRENT_SOURCE_DIR}/inputs/reference-laws.toml SPHSHEAR_REFERENCE_LAWS_TOML)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/inputs/reference-laws.toml)
configure_file(cmake/sphshear_reference_laws.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/generated/sphshear_reference_laws.hpp
               @ONLY)
# Build provenance: generated/sphshear_git.hpp defines SPHSHEAR_GIT_COMMIT (the commit of the source tree,
# "-dirty" with changes to tracked files, "unknown" without git). Written at configure time and refreshed at
# every build by the target sphshear_git, which rewrites the file only when its content changes (so that
# nothing recompiles at the same commit).
find_package(Git QUIET)
set(SPHSHEAR_GIT_HEADER ${CMAKE_CURRENT_BINARY_DIR}/generated/sphshear_git.hpp)
set(_sphshear_git_args -DSOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR} -DOUTPUT=${SPHSHEAR_GIT_HEADER}
    -DGIT_EXECUTABLE=${GIT_EXECUTABLE})
execute_process(COMMAND ${CMAKE_COMMAND} ${_sphshear_git_args} -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/sphshear_git.cmake)
add_custom_target(sphshear_git ALL
  COMMAND ${CMAKE_COMMAND} ${_sphshear_git_args} -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/sphshear_git.cmake
  BYPRODUCTS ${SPHSHEAR_GIT_HEADER}
  COMMENT "sphshear: commit of the source tree (generated/sphshear_git.hpp)"
  VERBATIM)

# ---- Kernels (header-only) ------------------------------------------------------------------------
# Installed, with the library's headers and the generated ones, into one directory (include/sphshear, see
# "Install" below). kernels/ is its own include root: its headers include each other, and are included from
# src/, by plain name ("types.hpp").
include(GNUInstallDirs)
set(SPHSHEAR_INSTALL_INCLUDEDIR ${CMAKE_INSTALL_INCLUDEDIR}/sphshear)
add_library(sphshear_kernels INTERFACE)
add_library(sphshear::kernels ALIAS sphshear_kernels)
set_target_properties(sphshear_kernels PROPERTIES EXPORT_NAME kernels)
target_include_directories(sphshear_kernels INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/kernels>
  $<BUILD_INTERFACE:${CMAKE_CURRENT_BINARY_DIR}/generated>
  $<INSTALL_INTERFACE:${SPHSHEAR_INSTALL_INCLUDEDIR}>)
target_link_libraries(sphshear_kernels INTERFACE Kokkos::kokkos)

# ---- Library: everything in src/ but src/app/main.cpp ---------------------------------------------
# src/ is in layers, one folder each, that include only downward and in no circle (scripts/check_layers.py,
# the test layers.includes): app/ (the command line), study/ (sweeps, calibration, analysis, prediction,
# fits), laws/ (the scaling laws) and engine/ (the time stepping, the run driver and what it uses) side by
# side, and io/ (files, input, text) beneath all; kernels/ is beneath engine/. src/ is the include root of the
# library's headers: they are included by their path below it ("io/config.hpp").
file(GLOB_RECURSE SPHSHEAR_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
list(FILTER SPHSHEAR_SOURCES EXCLUDE REGEX ".*/src/app/main\\.cpp$")
add_library(sphshear_core STATIC ${SPHSHEAR_SOURCES})
add_library(sphshear::core ALIAS sphshear_core)
set_target_properties(sphshear_core PROPERTIES EXPORT_NAME core)
target_include_directories(sphshear_core PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/src>
  $<INSTALL_INTERFACE:${SPHSHEAR_INSTALL_INCLUDEDIR}>)
# The private dependencies are link-only ones of the installed static library: sphshearConfig.cmake finds
# them again (cmake/sphshearConfig.cmake.in). CLI11 is the executable's alone (src/app/main.cpp).
target_link_libraries(sphshear_core
  PUBLIC sphshear_kernels Kokkos::kokkos Kokkos::kokkoskernels fmt::fmt
  PRIVATE sphshear_options tomlplusplus::tomlplusplus hdf5::hdf5)
target_include_directories(sphshear_core PRIVATE ${HDF5_C_INCLUDE_DIRS})
target_link_libraries(sphshear_core PRIVATE ${HDF5_C_LIBRARIES})
add_dependencies(sphshear_core sphshear_git)
# The headers are C++17: a project linking sphshear::core compiles with at least that.
target_compile_features(sphshear_core PUBLIC cxx_std_17)
string(TOUPPER "${SPHSHEAR_ENABLE_MPI}" _sphshear_mpi)
if(NOT _sphshear_mpi MATCHES "^(AUTO|ON|OFF)$")
  message(FATAL_ERROR "SPHSHEAR_ENABLE_MPI='${SPHSHEAR_ENABLE_MPI}' is not one of AUTO, ON, OFF")
endif()
set(SPHSHEAR_HAS_MPI OFF)
if(NOT _sphshear_mpi STREQUAL "OFF")
  if(_sphshear_mpi STREQUAL "ON")
    find_package(MPI REQUIRED COMPONENTS C)
  else()
    find_package(MPI QUIET COMPONENTS C)
  endif()
  if(MPI_C_FOUND)
    set(SPHSHEAR_HAS_MPI ON)
    # Only src/study/sweep_comm.cpp calls MPI (its C interface: the C++ bindings that some mpi.h pull in are left
    # out).
    set_source_files_properties(src/study/sweep_comm.cpp PROPERTIES COMPILE_DEFINITIONS
      "SPHSHEAR_HAS_MPI=1;OMPI_SKIP_MPICXX=1;MPICH_SKIP_MPICXX=1")
    target_link_libraries(sphshear_core PRIVATE MPI::MPI_C)
    message(STATUS "sphshear: MPI ${MPI_C_VERSION} (${MPIEXEC_EXECUTABLE}) for sweeps over ranks")
  else()
    message(STATUS "sphshear: no MPI found; sweeps run in one process (SPHSHEAR_ENABLE_MPI=ON to require it)")
  endif()
endif()
# Through Kokkos' nvcc_wrapper every .cpp goes through nvcc, whose front end turns toml++'s table visitors
# into code that g++ then rejects (and gives g++ member pointers in parentheses to warn about). The sources
# below include no Kokkos header, directly or not, so they go to the host compiler alone (the wrapper's
# --host-only). A Kokkos include added to one of them shows up in the CUDA compile check
# (scripts/gpu-compile-check.sh).
set(SPHSHEAR_HOST_ONLY_SOURCES src/study/analysis.cpp src/study/predict.cpp src/study/sweep_spec.cpp
    src/study/sweep_comm.cpp src/laws/laws.cpp src/laws/scaling_laws.cpp src/engine/averaging.cpp
    src/engine/checkpoint.cpp src/io/config.cpp src/io/h5io.cpp src/io/run_file.cpp src/io/run_file_layout.cpp
    src/io/file_safety.cpp src/io/xdmf.cpp src/io/provenance.cpp)
if(CMAKE_CXX_COMPILER MATCHES "nvcc_wrapper$")
  set_source_files_properties(${SPHSHEAR_HOST_ONLY_SOURCES} PROPERTIES COMPILE_OPTIONS "--host-only")
endif()

# The emulated device of the tests (src/engine/device_emulation.hpp): two more instantiations of the engine,
# on Serial and (where enabled) OpenMP, that run the devices' code paths on the host. Built with the tests of
# a host backend.
if(SPHSHEAR_ENABLE_TESTS AND (SPHSHEAR_BACKEND STREQUAL "OpenMP" OR SPHSHEAR_BACKEND STREQUAL "Serial"))
  set(_sphshear_emulation_default ON)
else()
  set(_sphshear_emulation_default OFF)
endif()
option(SPHSHEAR_DEVICE_EMULATION "Build the emulated device of the tests (host backends with Kokkos' Serial)"
       ${_sphshear_emulation_default})
if(SPHSHEAR_DEVICE_EMULATION)
  target_compile_definitions(sphshear_core PUBLIC SPHSHEAR_DEVICE_EMULATION=1)
endif()

add_executable(sphshear src/app/main.cpp)
target_link_libraries(sphshear PRIVATE sphshear_core sphshear_options CLI11::CLI11)

# ---- Install: `cmake --install BUILD --prefix P` -------------------------------------------------------
# P/bin/sphshear; P/lib/libsphshear_core.a; P/include/sphshear/ the headers of src/ in their folders (all
# but io/h5io.hpp, which needs HDF5's: io/config.hpp, engine/run.hpp, ...) with those of kernels/ and
# BUILD/generated/ beside the folders (types.hpp, sphshear_config.hpp); P/share/sphshear/ inputs/, docs/ and
# scripts/; and the CMake package P/lib/cmake/sphshear (find_package(sphshear) gives sphshear::core, README
# "Installing and using sphshear from CMake").
include(CMakePackageConfigHelpers)
set(SPHSHEAR_INSTALL_BINDIR ${CMAKE_INSTALL_BINDIR})
set(SPHSHEAR_INSTALL_DATADIR ${CMAKE_INSTALL_DATADIR}/sphshear)
set(SPHSHEAR_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/sphshear)
install(TARGETS sphshear RUNTIME DESTINATION ${SPHSHEAR_INSTALL_BINDIR})
# sphshear_options comes along as a link-only dependency of the static library (its link options: the
# sanitizers'); its compile options stay with the build.
set_target_properties(sphshear_options PROPERTIES EXPORT_NAME options)
install(TARGETS sphshear_core sphshear_kernels sphshear_options EXPORT sphshearTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY src/ DESTINATION ${SPHSHEAR_INSTALL_INCLUDEDIR}
  FILES_MATCHING PATTERN "*.hpp" PATTERN "h5io.hpp" EXCLUDE)
file(GLOB SPHSHEAR_KERNEL_HEADERS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/kernels/*.hpp)
install(FILES ${SPHSHEAR_KERNEL_HEADERS}
  ${CMAKE_CURRENT_BINARY_DIR}/generated/sphshear_config.hpp
  ${CMAKE_CURRENT_BINARY_DIR}/generated/sphshear_reference_laws.hpp
  ${SPHSHEAR_GIT_HEADER}
  DESTINATION ${SPHSHEAR_INSTALL_INCLUDEDIR})
install(DIRECTORY inputs docs DESTINATION ${SPHSHEAR_INSTALL_DATADIR})
install(DIRECTORY scripts DESTINATION ${SPHSHEAR_INSTALL_DATADIR} USE_SOURCE_PERMISSIONS
  PATTERN "__pycache__" EXCLUDE)
install(EXPORT sphshearTargets NAMESPACE sphshear:: DESTINATION ${SPHSHEAR_INSTALL_CMAKEDIR})
# HDF5 and MPI as this build found them, for a downstream project without the C language (the config's
# fallback for their find modules).
set(_sphshear_mpi_link_options "")
if(SPHSHEAR_HAS_MPI)
  get_target_property(_sphshear_mpi_link_options MPI::MPI_C INTERFACE_LINK_OPTIONS)
  if(NOT _sphshear_mpi_link_options)
    set(_sphshear_mpi_link_options "")
  endif()
endif()
configure_package_config_file(cmake/sphshearConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/sphshearConfig.cmake
  INSTALL_DESTINATION ${SPHSHEAR_INSTALL_CMAKEDIR}
  PATH_VARS SPHSHEAR_INSTALL_INCLUDEDIR SPHSHEAR_INSTALL_DATADIR SPHSHEAR_INSTALL_BINDIR)
# 0.x: a minor version may change the API.
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/sphshearConfigVersion.cmake
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/sphshearConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/sphshearConfigVersion.cmake
  DESTINATION ${SPHSHEAR_INSTALL_CMAKEDIR})

if(SPHSHEAR_ENABLE_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(SPHSHEAR_ENABLE_BENCHMARKS AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/perf/CMakeLists.txt)
  add_subdirectory(perf)
endif()
