find_package(Python 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG REQUIRED)
pybind11_add_module(_core
  module.cpp
  bind_basics.cpp
  bind_controller.cpp
  bind_projection.cpp
  bind_simulator.cpp
  bind_sweep.cpp
  bind_trajectory.cpp)
target_link_libraries(_core PRIVATE manreg::control manreg::sim)
target_compile_definitions(_core PRIVATE MANREG_VERSION="${PROJECT_VERSION}")
install(TARGETS _core DESTINATION manreg_core)
