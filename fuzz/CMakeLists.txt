# libFuzzer targets for the loaders of hostile input (docs/fuzzing.md): a project of its own, built with clang
# and without Kokkos (the loaders are host code): `bash scripts/fuzz.sh` configures, builds and runs it.
cmake_minimum_required(VERSION 3.20)
project(sphshear_fuzz LANGUAGES C CXX)
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "the fuzz targets need clang (libFuzzer): configure with -DCMAKE_CXX_COMPILER=clang++")
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(root ${CMAKE_CURRENT_SOURCE_DIR}/..)

find_package(HDF5 REQUIRED COMPONENTS C)
find_package(fmt REQUIRED)
find_package(tomlplusplus CONFIG QUIET)
if(NOT tomlplusplus_FOUND)
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(TOMLPP REQUIRED IMPORTED_TARGET tomlplusplus)
  add_library(tomlplusplus::tomlplusplus ALIAS PkgConfig::TOMLPP)
endif()

# The generated headers of the main build, from the same templates.
file(STRINGS ${root}/CMakeLists.txt _version_line REGEX "^project\\(sphshear VERSION")
string(REGEX MATCH "VERSION ([0-9.]+)" _m "${_version_line}")
set(PROJECT_VERSION ${CMAKE_MATCH_1})
set(SPHSHEAR_BACKEND "none (fuzz build)")
set(SPHSHEAR_ARCH "")
set(_backend_upper FUZZ)
file(READ ${root}/inputs/default.toml SPHSHEAR_DEFAULT_TOML)
file(READ ${root}/inputs/reference-laws.toml SPHSHEAR_REFERENCE_LAWS_TOML)
configure_file(${root}/cmake/sphshear_config.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/generated/sphshear_config.hpp @ONLY)
configure_file(${root}/cmake/sphshear_reference_laws.hpp.in
               ${CMAKE_CURRENT_BINARY_DIR}/generated/sphshear_reference_laws.hpp @ONLY)
# The provenance header (written once, at configure time: the fuzz targets record no commit that matters).
execute_process(COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${root}
                        -DOUTPUT=${CMAKE_CURRENT_BINARY_DIR}/generated/sphshear_git.hpp
                        -P ${root}/cmake/sphshear_git.cmake)

# toml++'s internal assertions are left out as in the release build, where NDEBUG removes them and GCC makes
# their assumptions no-ops. Here NDEBUG stays undefined (under clang it would turn them into
# __builtin_assume) and TOML_ASSERT is defined empty; the build type adds no flags (scripts/fuzz.sh passes an
# empty one). Everything runs under AddressSanitizer and UndefinedBehaviorSanitizer.
set(_sanitize -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
add_library(sphshear_loaders STATIC
  ${root}/src/io/config.cpp ${root}/src/io/h5io.cpp ${root}/src/io/run_file.cpp ${root}/src/io/run_file_layout.cpp
  ${root}/src/io/file_safety.cpp ${root}/src/io/provenance.cpp ${root}/src/io/xdmf.cpp
  ${root}/src/engine/averaging.cpp ${root}/src/engine/checkpoint.cpp ${root}/src/laws/laws.cpp
  ${root}/src/laws/scaling_laws.cpp ${root}/src/study/sweep_spec.cpp ${root}/src/study/sweep_points.cpp)
target_include_directories(sphshear_loaders PUBLIC ${root}/src ${CMAKE_CURRENT_BINARY_DIR}/generated
                           ${HDF5_C_INCLUDE_DIRS})
# (A function-like macro: CMake passes it as a compile option, not as a definition.)
target_compile_options(sphshear_loaders PUBLIC "-DTOML_ASSERT(expr)=((void)0)" -g -O1 ${_sanitize}
                       -fsanitize=fuzzer-no-link)
target_link_libraries(sphshear_loaders PUBLIC fmt::fmt tomlplusplus::tomlplusplus ${HDF5_C_LIBRARIES})
target_link_options(sphshear_loaders PUBLIC ${_sanitize})

foreach(t fuzz_config fuzz_hdf5)
  add_executable(${t} ${t}.cpp)
  target_link_libraries(${t} PRIVATE sphshear_loaders)
  target_link_options(${t} PRIVATE -fsanitize=fuzzer)
endforeach()
