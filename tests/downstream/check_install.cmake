# The test install.downstream (tests/CMakeLists.txt): installs the build into a prefix inside the build tree,
# then configures, builds and runs the project in this directory (find_package(sphshear), sphshear::core)
# against that prefix, with the compiler and generator of the build.
#
#   cmake -DBUILD_DIR=<build> -DPREFIX=<prefix> -DDOWNSTREAM_SOURCE=<this dir> -DDOWNSTREAM_BUILD=<dir>
#         -DCXX_COMPILER=<c++> -DGENERATOR=<generator> [-DMAKE_PROGRAM=<ninja>] [-DAPP_ARGS=<args>]
#         -P check_install.cmake
foreach(var BUILD_DIR PREFIX DOWNSTREAM_SOURCE DOWNSTREAM_BUILD CXX_COMPILER GENERATOR)
  if(NOT ${var})
    message(FATAL_ERROR "check_install.cmake: ${var} is required")
  endif()
endforeach()
string(FIND "${PREFIX}" "${BUILD_DIR}/" _at)
if(NOT _at EQUAL 0)
  message(FATAL_ERROR "check_install.cmake: the prefix ${PREFIX} is not inside the build tree ${BUILD_DIR}")
endif()

function(run_step name)
  string(TIMESTAMP _t0 "%s")
  execute_process(COMMAND ${ARGN} COMMAND_ECHO STDOUT RESULT_VARIABLE _rc)
  string(TIMESTAMP _t1 "%s")
  math(EXPR _dt "${_t1} - ${_t0}")
  if(NOT _rc EQUAL 0)
    message(FATAL_ERROR "install.downstream: ${name} failed (${_rc})")
  endif()
  message(STATUS "install.downstream: ${name} done in ${_dt} s")
endfunction()

# A fresh install and a fresh downstream build every time.
file(REMOVE_RECURSE "${PREFIX}" "${DOWNSTREAM_BUILD}")
run_step("cmake --install" "${CMAKE_COMMAND}" --install "${BUILD_DIR}" --prefix "${PREFIX}")
foreach(f bin/sphshear lib/cmake/sphshear/sphshearConfig.cmake lib/cmake/sphshear/sphshearConfigVersion.cmake
          include/sphshear/engine/simulation.hpp include/sphshear/types.hpp include/sphshear/sphshear_config.hpp
          include/sphshear/sphshear_git.hpp share/sphshear/inputs/default.toml)
  if(NOT EXISTS "${PREFIX}/${f}")
    message(FATAL_ERROR "install.downstream: ${PREFIX}/${f} was not installed")
  endif()
endforeach()

set(_configure "${CMAKE_COMMAND}" -S "${DOWNSTREAM_SOURCE}" -B "${DOWNSTREAM_BUILD}" -G "${GENERATOR}"
    "-DCMAKE_CXX_COMPILER=${CXX_COMPILER}" -DCMAKE_BUILD_TYPE=Release "-Dsphshear_ROOT=${PREFIX}"
    -DCMAKE_FIND_USE_PACKAGE_REGISTRY=OFF)
if(MAKE_PROGRAM)
  list(APPEND _configure "-DCMAKE_MAKE_PROGRAM=${MAKE_PROGRAM}")
endif()
run_step("downstream configure" ${_configure})
# The package found must be the one just installed.
file(STRINGS "${DOWNSTREAM_BUILD}/CMakeCache.txt" _dir REGEX "^sphshear_DIR:")
string(FIND "${_dir}" "=${PREFIX}/" _at)
if(_at EQUAL -1)
  message(FATAL_ERROR "install.downstream: the downstream project found another sphshear: ${_dir}")
endif()
run_step("downstream build" "${CMAKE_COMMAND}" --build "${DOWNSTREAM_BUILD}")
separate_arguments(_app_args UNIX_COMMAND "${APP_ARGS}")
run_step("downstream app" "${DOWNSTREAM_BUILD}/app" "${PREFIX}/bin/sphshear" "${DOWNSTREAM_BUILD}/work" ${_app_args})
