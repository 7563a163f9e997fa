# The control library's sources, listed once: cpp/control/CMakeLists.txt and the embedded
# builds (embedded/, embedded/host/) include this file. MANREG_CONTROL_EMBEDDED_SOURCES
# compile with -fno-exceptions -fno-rtti and use no streams (tools/check-no-exceptions);
# MANREG_CONTROL_HOST_SOURCES adds the file readers and the sampled splines
# (trajectory_data.cpp: std::ifstream, std::istringstream, Eigen's sparse LU).
set(MANREG_CONTROL_DIR ${CMAKE_CURRENT_LIST_DIR})
set(MANREG_CONTROL_EMBEDDED_SOURCES
  ${MANREG_CONTROL_DIR}/src/c_api.cpp
  ${MANREG_CONTROL_DIR}/src/config_error.cpp
  ${MANREG_CONTROL_DIR}/src/controller.cpp
  ${MANREG_CONTROL_DIR}/src/controller_config.cpp
  ${MANREG_CONTROL_DIR}/src/feedback_linearization.cpp
  ${MANREG_CONTROL_DIR}/src/gains.cpp
  ${MANREG_CONTROL_DIR}/src/maneuver_model.cpp
  ${MANREG_CONTROL_DIR}/src/model.cpp
  ${MANREG_CONTROL_DIR}/src/branch_and_bound.cpp
  ${MANREG_CONTROL_DIR}/src/projection.cpp
  ${MANREG_CONTROL_DIR}/src/projection_refine.cpp
  ${MANREG_CONTROL_DIR}/src/projection_table.cpp
  ${MANREG_CONTROL_DIR}/src/projection_tube.cpp
  ${MANREG_CONTROL_DIR}/src/reference_time.cpp
  ${MANREG_CONTROL_DIR}/src/trajectory.cpp
  ${MANREG_CONTROL_DIR}/src/trajectory_factories.cpp
  ${MANREG_CONTROL_DIR}/src/trajectory_rows.cpp
  ${MANREG_CONTROL_DIR}/src/vehicle.cpp)
set(MANREG_CONTROL_HOST_SOURCES ${MANREG_CONTROL_DIR}/src/trajectory_data.cpp)
set(MANREG_CONTROL_SOURCES ${MANREG_CONTROL_EMBEDDED_SOURCES} ${MANREG_CONTROL_HOST_SOURCES})

# The scalar of a control library target: double or float. float defines MANREG_CONTROL_FLOAT
# for the target and its users (manreg/real.hpp: Real, the f32 inline namespace) and, with GCC,
# compiles the control sources with -fsingle-precision-constant, so that their unsuffixed
# literals (0.5, 1e-3) are Real instead of promoting float arithmetic to software double on a
# single-precision FPU (PRIVATE: users' code keeps its own literals; the public headers'
# inline code writes Real(...) so it is the same either way).
function(manreg_control_scalar target scalar)
  if(scalar STREQUAL "float")
    target_compile_definitions(${target} PUBLIC MANREG_CONTROL_FLOAT)
    if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
      target_compile_options(${target} PRIVATE -fsingle-precision-constant)
      # Double on purpose: the C API's interface, the error messages' number formatting,
      # and the host file readers (Eigen's sparse LU).
      set_source_files_properties(${MANREG_CONTROL_DIR}/src/c_api.cpp
        ${MANREG_CONTROL_DIR}/src/config_error.cpp ${MANREG_CONTROL_DIR}/src/trajectory_data.cpp
        PROPERTIES COMPILE_OPTIONS -fno-single-precision-constant)
    endif()
  elseif(NOT scalar STREQUAL "double")
    message(FATAL_ERROR "MANREG_CONTROL_SCALAR must be double or float, not '${scalar}'")
  endif()
endfunction()
