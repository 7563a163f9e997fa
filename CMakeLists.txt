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
