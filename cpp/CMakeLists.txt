# Two libraries: manreg::control (model, gains, trajectory, projection, feedback
# linearization, controller, C API) for flight stacks, and manreg::sim (rigid body, mixer,
# attitude loop, disturbances, simulator, flight metrics) on top of it. control's include
# directory holds no sim header, so control cannot include one (tools/check-layers checks it
# in CI as well). manreg::core links both, for existing users.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
include(control/sources.cmake)
include(sim/sources.cmake)

function(manreg_library target export_name)
  add_library(${target} STATIC ${ARGN})
  add_library(manreg::${export_name} ALIAS ${target})
  set_target_properties(${target} PROPERTIES
    OUTPUT_NAME manreg_${export_name}
    EXPORT_NAME ${export_name}
    POSITION_INDEPENDENT_CODE ON)
  target_compile_features(${target} PUBLIC cxx_std_17)
  if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
    target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic)
  endif()
endfunction()

manreg_library(manreg_control control ${MANREG_CONTROL_SOURCES})
target_include_directories(manreg_control PUBLIC
  $<BUILD_INTERFACE:${MANREG_CONTROL_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(manreg_control PUBLIC Eigen3::Eigen)
manreg_control_scalar(manreg_control ${MANREG_CONTROL_SCALAR})
set(manreg_targets manreg_control)

if(MANREG_CONTROL_SCALAR STREQUAL "double")  # the simulator is double only
  manreg_library(manreg_sim sim ${MANREG_SIM_SOURCES})
  target_include_directories(manreg_sim PUBLIC
    $<BUILD_INTERFACE:${MANREG_SIM_DIR}/include>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  # The one private header the two share: the construction-time checks (require.hpp).
  target_include_directories(manreg_sim PRIVATE ${MANREG_CONTROL_DIR}/src)
  target_link_libraries(manreg_sim PUBLIC manreg_control)

  add_library(manreg_core INTERFACE)
  add_library(manreg::core ALIAS manreg_core)
  set_target_properties(manreg_core PROPERTIES EXPORT_NAME core)
  target_link_libraries(manreg_core INTERFACE manreg_control manreg_sim)
  list(APPEND manreg_targets manreg_sim manreg_core)
endif()

if(NOT SKBUILD)
  install(TARGETS ${manreg_targets} EXPORT manregTargets
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
    LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
  install(DIRECTORY control/include/manreg DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  if(TARGET manreg_sim)
    install(DIRECTORY sim/include/manreg DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  endif()
  set(MANREG_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/manreg)
  install(EXPORT manregTargets NAMESPACE manreg:: DESTINATION ${MANREG_CMAKE_DIR})
  configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/manregConfig.cmake.in
    ${CMAKE_CURRENT_BINARY_DIR}/manregConfig.cmake INSTALL_DESTINATION ${MANREG_CMAKE_DIR})
  write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/manregConfigVersion.cmake
    COMPATIBILITY SameMajorVersion)
  install(FILES ${CMAKE_CURRENT_BINARY_DIR}/manregConfig.cmake
    ${CMAKE_CURRENT_BINARY_DIR}/manregConfigVersion.cmake DESTINATION ${MANREG_CMAKE_DIR})
endif()

# Opt-in for builds that run only where they are built (never for wheels). PUBLIC: Eigen's
# alignment of fixed-size members depends on the instruction set, so users must match.
option(MANREG_NATIVE "Compile manreg with -march=native (not portable)" OFF)
if(MANREG_NATIVE AND CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(manreg_control PUBLIC -march=native)
endif()
