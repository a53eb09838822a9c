find_package(GTest REQUIRED)

file(GLOB SPHSHEAR_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(sphshear_tests ${SPHSHEAR_TEST_SOURCES})
target_link_libraries(sphshear_tests PRIVATE sphshear_core sphshear_options GTest::gtest)
target_include_directories(sphshear_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${HDF5_C_INCLUDE_DIRS})
target_link_libraries(sphshear_tests PRIVATE ${HDF5_C_LIBRARIES})
target_compile_definitions(sphshear_tests PRIVATE
  SPHSHEAR_SOURCE_DIR="${PROJECT_SOURCE_DIR}" SPHSHEAR_BINARY_DIR="${PROJECT_BINARY_DIR}")

# The suite runs once with one thread (every backend: Serial, OpenMP, ...) and once more with two threads
# (only the tests of threaded backends). Tests labelled "long" are the longer physics checks: they are
# excluded from the default label set and run with `ctest -L long`.
# GOMP_SPINCOUNT: a waiting OpenMP thread spins 1000 times before it sleeps, not libgomp's 300 000, so that the
# suite keeps its pace when other work shares the cores (the sweep tests' processes slowed 10x beside one busy
# process with the default; docs/sweep.md, "Other work on the same cores"). The speed of the tests alone is the
# same or better (97 s against 114 s, one run each).
set(_env "OMP_PROC_BIND=false;GOMP_SPINCOUNT=1000")
add_test(NAME unit.threads1
  COMMAND sphshear_tests --kokkos-threads=1 --gtest_filter=-LongPhysics.*)
add_test(NAME unit.threads2
  COMMAND sphshear_tests --kokkos-threads=2 --gtest_filter=*OpenMP*:-LongPhysics.*)
add_test(NAME long.threads2
  COMMAND sphshear_tests --kokkos-threads=2 --gtest_filter=LongPhysics.*)
set_tests_properties(unit.threads1 unit.threads2 PROPERTIES LABELS "unit" ENVIRONMENT "${_env}" TIMEOUT 900)
set_tests_properties(long.threads2 PROPERTIES LABELS "long" ENVIRONMENT "${_env}" TIMEOUT 3600)
