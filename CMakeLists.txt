cmake_minimum_required(VERSION 3.20)
# The one place the version is written: pyproject.toml reads it from here, the module from
# MANREG_VERSION.
project(manreg VERSION 0.1.0 LANGUAGES CXX)

option(MANREG_BUILD_TESTS "Build the C++ unit tests (needs doctest)" OFF)
option(MANREG_BUILD_BENCH "Build the C++ benchmarks (needs Google Benchmark)" OFF)
option(MANREG_BUILD_PYTHON "Build the pybind11 module manreg_core._core" OFF)
option(MANREG_BUILD_FUZZ "Build the libFuzzer targets in fuzz/ (clang; see tools/fuzz-smoke)" OFF)
if(SKBUILD)
  set(MANREG_BUILD_PYTHON ON)
endif()
# The control library's scalar (a build option, not a template: a flight stack picks one). float
# builds manreg::control alone: the simulator, the tests, the benchmarks and the Python module
# are double (embedded/host tests the float library against the double one).
set(MANREG_CONTROL_SCALAR double CACHE STRING "Scalar of manreg::control: double or float")
set_property(CACHE MANREG_CONTROL_SCALAR PROPERTY STRINGS double float)
if(MANREG_CONTROL_SCALAR STREQUAL "float")
  foreach(opt IN ITEMS MANREG_BUILD_TESTS MANREG_BUILD_BENCH MANREG_BUILD_PYTHON MANREG_BUILD_FUZZ)
    if(${opt})
      message(FATAL_ERROR "MANREG_CONTROL_SCALAR=float builds manreg::control only: ${opt} needs "
                          "the double build (set it OFF)")
    endif()
  endforeach()
elseif(NOT MANREG_CONTROL_SCALAR STREQUAL "double")
  message(FATAL_ERROR "MANREG_CONTROL_SCALAR must be double or float, not '${MANREG_CONTROL_SCALAR}'")
endif()

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# pip builds get Eigen from the cmeel-eigen wheel, which installs under
# <site-packages>/cmeel.prefix; CMake does not look there by itself.
foreach(prefix IN LISTS CMAKE_PREFIX_PATH)
  if(EXISTS "${prefix}/cmeel.prefix")
    list(APPEND CMAKE_PREFIX_PATH "${prefix}/cmeel.prefix")
  endif()
endforeach()
if(SKBUILD AND DEFINED SKBUILD_PLATLIB_DIR AND EXISTS "${SKBUILD_PLATLIB_DIR}/cmeel.prefix")
  list(APPEND CMAKE_PREFIX_PATH "${SKBUILD_PLATLIB_DIR}/cmeel.prefix")
endif()
find_package(Eigen3 3.4 CONFIG REQUIRED)
message(STATUS "manreg: Eigen ${Eigen3_VERSION} from ${Eigen3_DIR}")

add_subdirectory(cpp)

if(MANREG_BUILD_PYTHON)
  add_subdirectory(bindings)
endif()
if(MANREG_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests/cpp)
endif()
if(MANREG_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(MANREG_BUILD_FUZZ)
  add_subdirectory(fuzz)
endif()
