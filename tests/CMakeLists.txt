find_package(GTest REQUIRED)

file(GLOB SPHSHEAR_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(sphshear_tests ${SPHSHEAR_TEST_SOURCES})
target_link_libraries(sphshear_tests PRIVATE sphshear_core sphshear_options GTest::gtest)
target_include_directories(sphshear_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${HDF5_C_INCLUDE_DIRS})
target_link_libraries(sphshear_tests PRIVATE ${HDF5_C_LIBRARIES})
target_compile_definitions(sphshear_tests PRIVATE
  SPHSHEAR_SOURCE_DIR="${PROJECT_SOURCE_DIR}" SPHSHEAR_BINARY_DIR="${PROJECT_BINARY_DIR}")
if(SPHSHEAR_SANITIZE)
  target_compile_definitions(sphshear_tests PRIVATE SPHSHEAR_TESTS_SANITIZED=1)
endif()
if(SPHSHEAR_HAS_MPI AND MPIEXEC_EXECUTABLE)
  target_compile_definitions(sphshear_tests PRIVATE SPHSHEAR_TEST_MPIEXEC="${MPIEXEC_EXECUTABLE}")
endif()

# The suite runs once with one thread (every backend: Serial, OpenMP, ...) and once more with two threads
# (only the tests of threaded backends, selected by their type parameter: --backend, tests/main.cpp). Tests labelled "long" are the longer physics checks: they are
# excluded from the default label set and run with `ctest -L long`.
# GOMP_SPINCOUNT: a waiting OpenMP thread spins 1000 times before it sleeps, not libgomp's 300 000, so that the
# suite keeps its pace when other work shares the cores (the sweep tests' processes slowed 10x beside one busy
# process with the default; docs/performance.md, "Other work on the same cores"). The speed of the tests
# alone is the same or better (97 s against 114 s, one run each).
set(_env "OMP_PROC_BIND=false;GOMP_SPINCOUNT=1000")
if(SPHSHEAR_SANITIZE)
  # Under the sanitizers (three to four times slower) the one-thread suite runs as two GoogleTest shards,
  # which the asan test preset runs at once (a core each), each with a temporary directory of its own.
  foreach(shard 0 1)
    set(_tmp ${CMAKE_CURRENT_BINARY_DIR}/tmp-shard${shard})
    file(MAKE_DIRECTORY ${_tmp})
    # Sweep.PaperSmokeTier (9 runs of the paper's smoke tier, 2.5-3.5 min in the OpenMP build) takes over
    # half an hour on 2 cores; the smaller sweep tests cover the same code.
    add_test(NAME unit.threads1.shard${shard}
      COMMAND sphshear_tests --kokkos-threads=1 --gtest_filter=-LongPhysics.*:Sweep.PaperSmokeTier)
    set_tests_properties(unit.threads1.shard${shard} PROPERTIES LABELS "unit" TIMEOUT 3600
      ENVIRONMENT "${_env};GTEST_TOTAL_SHARDS=2;GTEST_SHARD_INDEX=${shard};TMPDIR=${_tmp}")
  endforeach()
else()
  add_test(NAME unit.threads1
    COMMAND sphshear_tests --kokkos-threads=1 --gtest_filter=-LongPhysics.*)
  set_tests_properties(unit.threads1 PROPERTIES LABELS "unit" ENVIRONMENT "${_env}" TIMEOUT 900)
endif()
add_test(NAME unit.threads2
  COMMAND sphshear_tests --kokkos-threads=2 --backend=OpenMP --gtest_filter=-LongPhysics.*)
add_test(NAME long.threads2
  COMMAND sphshear_tests --kokkos-threads=2 --gtest_filter=LongPhysics.*)
set_tests_properties(unit.threads2 PROPERTIES LABELS "unit" ENVIRONMENT "${_env}" TIMEOUT 900)
set_tests_properties(long.threads2 PROPERTIES LABELS "long" ENVIRONMENT "${_env}" TIMEOUT 3600)

# ---- layers.includes: the includes of src/ and kernels/ run only downward through the layers, without a circle
# (scripts/check_layers.py, CMakeLists.txt "Library"); layers.self_test: the check finds each kind of fault in
# trees made with one. Python alone, well under a second.
add_test(NAME layers.includes COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/scripts/check_layers.py)
add_test(NAME layers.self_test COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/scripts/check_layers.py --self-test)
set_tests_properties(layers.includes layers.self_test PROPERTIES LABELS "unit" TIMEOUT 60)

# ---- The XDMF sidecar (src/io/xdmf.hpp) read by meshio and by ParaView -----------------------------------
# Each makes a small run of its own. They report "skipped" (exit 77) where python3-meshio, or ParaView's
# pvpython with xvfb-run (Debian: python3-paraview, xvfb), is not installed.
add_test(NAME python.xdmf_meshio
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/python/test_xdmf.py)
add_test(NAME paraview.xdmf
  COMMAND sh -c "command -v pvpython >/dev/null && command -v xvfb-run >/dev/null || { echo 'skipped: pvpython or xvfb-run is not installed'; exit 77; }; exec xvfb-run -a pvpython --force-offscreen-rendering \"$0\" --png \"$1\""
          ${CMAKE_CURRENT_SOURCE_DIR}/python/paraview_xdmf.py ${CMAKE_CURRENT_BINARY_DIR}/paraview-last-snapshot.png)
# --json of run, ensemble, predict, analyze and info, checked against the files they write.
add_test(NAME python.json COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/python/test_json.py)
set_tests_properties(python.xdmf_meshio paraview.xdmf python.json PROPERTIES LABELS "unit" TIMEOUT 300 SKIP_RETURN_CODE 77
  ENVIRONMENT "${_env};SPHSHEAR_EXE=$<TARGET_FILE:sphshear>")

# ---- python.scripts: the Python reader and plots (tests/python/test_scripts.py) ---------------------------
# Makes a small run with this build's sphshear, reads it with scripts/sphshear_io.py and plots it with
# scripts/plot_run.py and plot_structure.py, and draws the fuzz corpus' analysis file with plot_figures.py
# (about 30 s on 2 cores). Registered only when /usr/bin/python3 has h5py, matplotlib and numpy.
execute_process(COMMAND /usr/bin/python3 -c "import h5py, matplotlib, numpy"
  RESULT_VARIABLE _python_scripts_rc OUTPUT_QUIET ERROR_QUIET)
if(_python_scripts_rc STREQUAL "0")
  add_test(NAME python.scripts COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/python/test_scripts.py)
  set_tests_properties(python.scripts PROPERTIES LABELS "unit" TIMEOUT 300
    ENVIRONMENT "${_env};SPHSHEAR_EXE=$<TARGET_FILE:sphshear>")
else()
  message(STATUS "python.scripts not registered: /usr/bin/python3 with h5py, matplotlib and numpy not found")
endif()

# ---- install.downstream: the install and its CMake package, used from a project outside sphshear ---------
# Installs this build into install-test/ of the build tree (cmake --install), then configures and builds
# tests/downstream (find_package(sphshear), sphshear::core) against it with the same compiler and generator,
# and runs it: a small case through the library, checked against itself and against the installed
# executable (tests/downstream/app.cpp). About 25 s on 2 cores (6 s of it the downstream compile).
if(SPHSHEAR_BACKEND STREQUAL "OpenMP")
  set(_downstream_threads 2)
else()
  set(_downstream_threads 1)
endif()
add_test(NAME install.downstream
  COMMAND ${CMAKE_COMMAND}
    -DBUILD_DIR=${PROJECT_BINARY_DIR}
    -DPREFIX=${PROJECT_BINARY_DIR}/install-test
    -DDOWNSTREAM_SOURCE=${CMAKE_CURRENT_SOURCE_DIR}/downstream
    -DDOWNSTREAM_BUILD=${CMAKE_CURRENT_BINARY_DIR}/downstream
    -DCXX_COMPILER=${CMAKE_CXX_COMPILER}
    -DGENERATOR=${CMAKE_GENERATOR}
    -DMAKE_PROGRAM=${CMAKE_MAKE_PROGRAM}
    -DAPP_ARGS=--kokkos-threads=${_downstream_threads}
    -P ${CMAKE_CURRENT_SOURCE_DIR}/downstream/check_install.cmake)
set_tests_properties(install.downstream PROPERTIES LABELS "unit" TIMEOUT 600 ENVIRONMENT "${_env}")
