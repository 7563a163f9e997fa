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
