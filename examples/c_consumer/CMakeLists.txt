# A C99 downstream project: finds the installed manreg package and runs a 100 Hz controller
# task through the C API (manreg/manreg.h). The library is C++: CXX links it.
cmake_minimum_required(VERSION 3.20)
project(manreg_c_consumer LANGUAGES C CXX)
find_package(manreg 0.1 CONFIG REQUIRED COMPONENTS control)
add_executable(controller_task main.c)
set_target_properties(controller_task PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
target_link_libraries(controller_task PRIVATE manreg::control m)
