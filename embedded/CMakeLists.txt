# The Cortex-M4F test image: the control library's sources (cpp/control, float by default:
# MANREG_M4F_SCALAR=double for the soft-double build), the C API, and the scripted steps of
# test_image/cases.cpp, for QEMU's netduinoplus2 (STM32F405).
#   cmake -S embedded -B build/embedded/m4f -DCMAKE_TOOLCHAIN_FILE=embedded/cortex-m4f.cmake \
#         -DMANREG_SCRIPTED_STATES=<dir with scripted_states.h from embedded/host>
# tools/embedded-test runs the whole chain.
cmake_minimum_required(VERSION 3.20)
project(manreg_embedded LANGUAGES C CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
if(NOT CMAKE_SYSTEM_PROCESSOR STREQUAL "arm")
  message(FATAL_ERROR "configure with -DCMAKE_TOOLCHAIN_FILE=embedded/cortex-m4f.cmake")
endif()
set(MANREG_SCRIPTED_STATES "" CACHE PATH "directory holding scripted_states.h (embedded/host)")
if(NOT EXISTS "${MANREG_SCRIPTED_STATES}/scripted_states.h")
  message(FATAL_ERROR "MANREG_SCRIPTED_STATES: no scripted_states.h in '${MANREG_SCRIPTED_STATES}'")
endif()
set(EIGEN3_INCLUDE_DIR /usr/include/eigen3 CACHE PATH "Eigen headers (header-only)")
find_package(Python3 REQUIRED COMPONENTS Interpreter)

set(repo ${CMAKE_CURRENT_SOURCE_DIR}/..)
include(${repo}/cpp/control/sources.cmake)
# Control only: no simulator, mixer, attitude loop or disturbances.
set(MANREG_M4F_SCALAR float CACHE STRING "Scalar of the control library on the M4F: float or double")
add_library(manreg_control_m4f STATIC ${MANREG_CONTROL_EMBEDDED_SOURCES})
manreg_control_scalar(manreg_control_m4f ${MANREG_M4F_SCALAR})
target_include_directories(manreg_control_m4f PUBLIC ${MANREG_CONTROL_DIR}/include)
target_include_directories(manreg_control_m4f SYSTEM PUBLIC ${EIGEN3_INCLUDE_DIR})
# Eigen on bare metal: no assertions; 8-byte alignment is all the M4 needs (no SIMD).
target_compile_definitions(manreg_control_m4f PUBLIC EIGEN_NO_DEBUG EIGEN_DONT_VECTORIZE)
# Error messages' numbers without libstdc++'s floating std::to_chars (130 KB of flash).
target_compile_definitions(manreg_control_m4f PRIVATE MANREG_COMPACT_NUMBERS)
# Flash: the step's sources at -O2, construction's at -Os (Release), then link-time
# optimisation of the library (embedded/README.md, Flash). MANREG_M4F_SPLIT=OFF compiles all
# at the build type's level; MANREG_M4F_LTO=OFF keeps one object per source in the map.
set(MANREG_M4F_SPEED_SOURCES controller.cpp reference_time.cpp trajectory.cpp
  feedback_linearization.cpp projection.cpp projection_refine.cpp
  CACHE STRING "control sources (cpp/control/src) kept at -O2 when MANREG_M4F_SPLIT is on")
option(MANREG_M4F_SPLIT "Release: compile the control sources outside MANREG_M4F_SPEED_SOURCES at -Os" ON)
option(MANREG_M4F_LTO "link-time optimisation of the control library" ON)
if(MANREG_M4F_SPLIT AND CMAKE_BUILD_TYPE STREQUAL "Release")
  foreach(source ${MANREG_CONTROL_EMBEDDED_SOURCES})
    get_filename_component(name ${source} NAME)
    if(NOT name IN_LIST MANREG_M4F_SPEED_SOURCES)
      set_property(SOURCE ${source} APPEND PROPERTY COMPILE_OPTIONS -Os)
    endif()
  endforeach()
endif()
if(MANREG_M4F_LTO)
  # Only the library is LTO (the map's ltrans objects are its code); -ffat-lto-objects
  # keeps plain objects in the archive for non-LTO links.
  target_compile_options(manreg_control_m4f PRIVATE -flto -ffat-lto-objects)
endif()

set(figure8_csv
  ${repo}/tests/data/crazyswarm/crazyswarm2__crazyflie_examples__crazyflie_examples__data__figure8.csv)
set(gen ${CMAKE_CURRENT_BINARY_DIR}/generated)
add_custom_command(OUTPUT ${gen}/figure8_table.h
  COMMAND ${CMAKE_COMMAND} -E make_directory ${gen}
  COMMAND Python3::Interpreter ${repo}/embedded/gen_crazyswarm_table.py ${figure8_csv} figure8
          ${gen}/figure8_table.h
  DEPENDS ${repo}/embedded/gen_crazyswarm_table.py ${figure8_csv} VERBATIM)

add_executable(manreg_test_image test_image/main.cpp test_image/cases.cpp startup.c
  ${gen}/figure8_table.h)
set_target_properties(manreg_test_image PROPERTIES SUFFIX .elf)
target_include_directories(manreg_test_image PRIVATE ${gen} ${MANREG_SCRIPTED_STATES}
  ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(manreg_test_image PRIVATE manreg_control_m4f)
target_link_options(manreg_test_image PRIVATE -T${CMAKE_CURRENT_SOURCE_DIR}/stm32f405.ld
  -Wl,-Map=${CMAKE_CURRENT_BINARY_DIR}/manreg_test_image.map -Wl,--print-memory-usage)
if(MANREG_M4F_LTO)
  target_link_options(manreg_test_image PRIVATE -flto -flto-partition=one)
endif()
set_target_properties(manreg_test_image PROPERTIES LINK_DEPENDS
  ${CMAKE_CURRENT_SOURCE_DIR}/stm32f405.ld)
add_custom_command(TARGET manreg_test_image POST_BUILD
  COMMAND ${CMAKE_SIZE} $<TARGET_FILE:manreg_test_image>)
