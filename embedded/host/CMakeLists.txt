# Host side of the embedded test: the scripted states (simulator) and the reference steps.
cmake_minimum_required(VERSION 3.20)
project(manreg_embedded_host LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Python3 REQUIRED COMPONENTS Interpreter)

set(repo ${CMAKE_CURRENT_SOURCE_DIR}/../..)
include(${repo}/cpp/control/sources.cmake)
include(${repo}/cpp/sim/sources.cmake)
add_library(manreg_control_host STATIC ${MANREG_CONTROL_SOURCES})
target_include_directories(manreg_control_host PUBLIC ${MANREG_CONTROL_DIR}/include)
target_link_libraries(manreg_control_host PUBLIC Eigen3::Eigen)
# The same sources in float (MANREG_CONTROL_FLOAT, manreg::f32): the Cortex-M4F's scalar.
add_library(manreg_control_host_float STATIC ${MANREG_CONTROL_SOURCES})
target_include_directories(manreg_control_host_float PUBLIC ${MANREG_CONTROL_DIR}/include)
target_link_libraries(manreg_control_host_float PUBLIC Eigen3::Eigen)
manreg_control_scalar(manreg_control_host_float float)

add_executable(gen_states gen_states.cpp ${MANREG_SIM_SOURCES})
target_include_directories(gen_states PRIVATE ${MANREG_SIM_DIR}/include ${MANREG_CONTROL_DIR}/src)
target_link_libraries(gen_states PRIVATE manreg_control_host)

set(figure8_csv
  ${repo}/tests/data/crazyswarm/crazyswarm2__crazyflie_examples__crazyflie_examples__data__figure8.csv)
set(gen ${CMAKE_CURRENT_BINARY_DIR}/generated)
add_custom_command(OUTPUT ${gen}/scripted_states.h
  COMMAND ${CMAKE_COMMAND} -E make_directory ${gen}
  COMMAND gen_states ${figure8_csv} ${gen}/scripted_states.h
  DEPENDS gen_states ${figure8_csv} VERBATIM)
add_custom_command(OUTPUT ${gen}/figure8_table.h
  COMMAND ${CMAKE_COMMAND} -E make_directory ${gen}
  COMMAND Python3::Interpreter ${repo}/embedded/gen_crazyswarm_table.py ${figure8_csv} figure8
          ${gen}/figure8_table.h
  DEPENDS ${repo}/embedded/gen_crazyswarm_table.py ${figure8_csv} VERBATIM)

add_executable(host_cases ${repo}/embedded/test_image/host_main.cpp
  ${repo}/embedded/test_image/cases.cpp ${gen}/scripted_states.h ${gen}/figure8_table.h)
target_include_directories(host_cases PRIVATE ${gen})
target_link_libraries(host_cases PRIVATE manreg_control_host)
# The same steps from the float library (check_image.py --against-double compares them).
add_executable(host_cases_float ${repo}/embedded/test_image/host_main.cpp
  ${repo}/embedded/test_image/cases.cpp ${gen}/scripted_states.h ${gen}/figure8_table.h)
target_include_directories(host_cases_float PRIVATE ${gen})
target_link_libraries(host_cases_float PRIVATE manreg_control_host_float)

# The float controller on the safety inputs: finite outputs, success on sane inputs.
add_executable(float_safety float_safety.cpp)
target_link_libraries(float_safety PRIVATE manreg_control_host_float)

# Heap bytes by projection table size (the memory budget's data).
add_executable(table_bytes table_bytes.cpp)
target_link_libraries(table_bytes PRIVATE manreg_control_host)

# The float controller in the double simulator (float_adapter: the float library behind plain
# types; float_in_sim: the simulator and the double library): the paper's scenarios' metrics
# in float against double.
add_library(float_adapter STATIC float_adapter.cpp)
target_link_libraries(float_adapter PRIVATE manreg_control_host_float)
add_executable(float_in_sim float_in_sim.cpp ${gen}/figure8_table.h ${MANREG_SIM_SOURCES})
target_include_directories(float_in_sim PRIVATE ${MANREG_SIM_DIR}/include ${MANREG_CONTROL_DIR}/src
                                                ${gen})
target_link_libraries(float_in_sim PRIVATE manreg_control_host float_adapter)
