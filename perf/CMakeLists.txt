# Benchmarks (docs/performance.md): bench_kernels (Google Benchmark, one benchmark per kernel and size),
# bench_step (end-to-end Simulation::step() with per-phase shares and FLOP rate, with and without the
# neighbour-list skin, and Ensemble::step() with several members) and bench_launches (the step in one
# launch against a launch per phase, interleaved in one process). perf/run.sh runs both on
# 1 and 2 threads. The smoke tests below (label "benchmark", excluded from the unit test presets) only check
# that the benchmarks still build and run; run them with `ctest --test-dir build/openmp -L benchmark`.
find_package(benchmark REQUIRED)

add_executable(bench_kernels bench_kernels.cpp)
target_link_libraries(bench_kernels PRIVATE sphshear_core sphshear_options benchmark::benchmark)

add_executable(bench_step bench_step.cpp)
target_link_libraries(bench_step PRIVATE sphshear_core sphshear_options)

add_executable(bench_launches bench_launches.cpp)
target_link_libraries(bench_launches PRIVATE sphshear_core sphshear_options)

if(SPHSHEAR_ENABLE_TESTS)
  add_test(NAME benchmark.kernels.smoke
    COMMAND bench_kernels --kokkos-threads=2 --benchmark_filter=/1000/ --benchmark_min_time=0.01)
  add_test(NAME benchmark.step.smoke
    COMMAND bench_step --kokkos-threads=2 --quick --n-per-side 10,20
            --json ${CMAKE_CURRENT_BINARY_DIR}/bench_step.smoke.json)
  # perf/compare.py, the paired comparison of two builds (here the same one twice), once and briefly.
  add_test(NAME benchmark.compare.smoke
    COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/compare.py --quick --rounds 1 --threads 2
            --ensemble 1,2 $<TARGET_FILE:bench_step> SPHSHEAR_ROW_BLOCKS=1@$<TARGET_FILE:bench_step>)
  add_test(NAME benchmark.launches.smoke COMMAND bench_launches --kokkos-threads=2 --rounds 2 --steps 5)
  set_tests_properties(benchmark.kernels.smoke benchmark.step.smoke benchmark.compare.smoke
    benchmark.launches.smoke PROPERTIES
    LABELS "benchmark" ENVIRONMENT "OMP_PROC_BIND=false" TIMEOUT 120)
endif()
