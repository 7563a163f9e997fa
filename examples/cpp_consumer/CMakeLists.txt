# A downstream project: finds the installed control library (no simulator) and runs one
# control step.
cmake_minimum_required(VERSION 3.20)
project(manreg_consumer LANGUAGES CXX)
find_package(manreg 0.1 CONFIG REQUIRED COMPONENTS control)
add_executable(one_control_step main.cpp)
target_link_libraries(one_control_step PRIVATE manreg::control)
