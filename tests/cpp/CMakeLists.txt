find_package(doctest CONFIG REQUIRED)
add_executable(manreg_tests
  main.cpp
  test_allocation_counter.cpp
  test_c_api.cpp
  test_config_error.cpp
  test_memory_budget.cpp
  test_controller.cpp
  test_disturbance_rejection.cpp
  test_feedback_linearization.cpp
  test_gains.cpp
  test_newton_1d.cpp
  test_projection.cpp
  test_projection_certified.cpp
  test_projection_hysteresis.cpp
  test_projection_random.cpp
  test_projection_table.cpp
  test_projection_tube.cpp
  test_reference_time.cpp
  test_safety.cpp
  test_simulator.cpp
  test_trajectory.cpp)
target_link_libraries(manreg_tests PRIVATE manreg::core doctest::doctest)
# The projection's parts are tested on their own: their internal headers.
target_include_directories(manreg_tests PRIVATE ${PROJECT_SOURCE_DIR}/cpp/control/src)
# Real trajectory files, bundled in tests/data (MIT, see its LICENSE); MANREG_DATA_DIR overrides.
set(MANREG_DEFAULT_DATA_DIR "${PROJECT_SOURCE_DIR}/tests/data/crazyswarm")
target_compile_definitions(manreg_tests PRIVATE MANREG_DEFAULT_DATA_DIR="${MANREG_DEFAULT_DATA_DIR}")
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(manreg_tests PRIVATE -Wall -Wextra)
endif()
# One CTest test per doctest case, so that `ctest -j N` spreads the suite over the cores (the
# sanitizer builds are 30-60x slower than Release). Running manreg_tests alone runs them all.
# Each must run exactly its one case and pass it: a name the filter misses would run nothing.
include(doctest)
doctest_discover_tests(manreg_tests
  PROPERTIES PASS_REGULAR_EXPRESSION "test cases: +1 \\| +1 passed \\| +0 failed")
