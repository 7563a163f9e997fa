include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

add_library(manreg_core STATIC
  src/attitude_controller.cpp
  src/c_api.cpp
  src/controller.cpp
  src/disturbance.cpp
  src/feedback_linearization.cpp
  src/flight_metrics.cpp
  src/gains.cpp
  src/mixer.cpp
  src/model.cpp
  src/projection.cpp
  src/reference_time.cpp
  src/simulator.cpp
  src/trajectory.cpp
  src/vehicle.cpp)
add_library(manreg::core ALIAS manreg_core)
set_target_properties(manreg_core PROPERTIES
  OUTPUT_NAME manreg
  EXPORT_NAME core
  POSITION_INDEPENDENT_CODE ON)
target_compile_features(manreg_core PUBLIC cxx_std_17)
target_include_directories(manreg_core PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(manreg_core PUBLIC Eigen3::Eigen)
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(manreg_core PRIVATE -Wall -Wextra -Wpedantic)
endif()

if(NOT SKBUILD)
  install(TARGETS manreg_core EXPORT manregTargets
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
    LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
  install(DIRECTORY include/manreg DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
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
  target_compile_options(manreg_core PUBLIC -march=native)
endif()
