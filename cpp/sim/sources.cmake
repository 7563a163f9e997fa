# The simulation library's sources, listed once (cpp/sim/CMakeLists.txt, embedded/host/).
set(MANREG_SIM_DIR ${CMAKE_CURRENT_LIST_DIR})
set(MANREG_SIM_SOURCES
  ${MANREG_SIM_DIR}/src/attitude_controller.cpp
  ${MANREG_SIM_DIR}/src/disturbance.cpp
  ${MANREG_SIM_DIR}/src/flight_metrics.cpp
  ${MANREG_SIM_DIR}/src/mixer.cpp
  ${MANREG_SIM_DIR}/src/simulator.cpp
  ${MANREG_SIM_DIR}/src/simulator_config.cpp)
