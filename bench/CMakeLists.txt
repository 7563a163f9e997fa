# Benchmarks (MANREG_BUILD_BENCH=ON): Google Benchmark microbenchmarks, a per-call latency
# harness and a driver for instruction counts under callgrind. See bench/README.md.
find_package(benchmark REQUIRED)

# Real trajectory files, bundled in tests/data (MIT, see its LICENSE); MANREG_DATA_DIR overrides.
set(MANREG_BENCH_DATA_DIR "${PROJECT_SOURCE_DIR}/tests/data/crazyswarm")

# The simulator benchmarks need its implementation, not only its header.
set(MANREG_BENCH_HAVE_SIMULATOR OFF)
if(EXISTS "${PROJECT_SOURCE_DIR}/cpp/sim/src/simulator.cpp")
  set(MANREG_BENCH_HAVE_SIMULATOR ON)
endif()

function(manreg_bench_target name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE manreg::core)
  target_compile_definitions(${name} PRIVATE MANREG_DEFAULT_DATA_DIR="${MANREG_BENCH_DATA_DIR}")
  if(MANREG_BENCH_HAVE_SIMULATOR)
    target_compile_definitions(${name} PRIVATE MANREG_BENCH_HAVE_SIMULATOR=1)
  endif()
  if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
    target_compile_options(${name} PRIVATE -Wall -Wextra)
  endif()
endfunction()

set(MANREG_GBENCH bench_trajectory bench_projection bench_controller)
if(MANREG_BENCH_HAVE_SIMULATOR)
  list(APPEND MANREG_GBENCH bench_simulator)
endif()
foreach(name IN LISTS MANREG_GBENCH)
  manreg_bench_target(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE benchmark::benchmark)
endforeach()
manreg_bench_target(latency latency.cpp)
manreg_bench_target(callgrind_driver callgrind_driver.cpp)

# Smoke tests so the benchmarks cannot rot: every benchmark once, briefly (Google
# Benchmark 1.7.1 takes --benchmark_min_time in plain seconds), the harnesses on tiny
# inputs. The numbers they print are not checked; a crash or a failed setup is.
foreach(name IN LISTS MANREG_GBENCH)
  add_test(NAME ${name}_smoke COMMAND ${name} --benchmark_min_time=0.002 --benchmark_repetitions=1)
  set_tests_properties(${name}_smoke PROPERTIES TIMEOUT 60 LABELS bench)
endforeach()
add_test(NAME latency_smoke COMMAND latency --queries 200 --repeats 1)
add_test(NAME callgrind_driver_smoke COMMAND callgrind_driver warm_figure8 1000)
set_tests_properties(latency_smoke callgrind_driver_smoke PROPERTIES TIMEOUT 60 LABELS bench)
