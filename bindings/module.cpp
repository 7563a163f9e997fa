// manreg_core._core: the pybind11 module. Each concept binds itself in its own file.
#include <pybind11/pybind11.h>

namespace py = pybind11;

void bind_basics(py::module_& m);      // bind_basics.cpp: vehicle, model, FL, gains, status
void bind_trajectory(py::module_& m);  // bind_trajectory.cpp
void bind_projection(py::module_& m);  // bind_projection.cpp
void bind_controller(py::module_& m);  // bind_controller.cpp
void bind_simulator(py::module_& m);   // bind_simulator.cpp
void bind_sweep(py::module_& m);       // bind_sweep.cpp: fly_batch

PYBIND11_MODULE(_core, m) {
  m.doc() =
      "manreg C++ core: vectored-thrust model, feedback linearization, trajectories, "
      "projection operator and the tracking / maneuver-regulation controller.";
  m.attr("__version__") = MANREG_VERSION;
  bind_basics(m);
  bind_trajectory(m);
  bind_projection(m);
  bind_controller(m);
  bind_simulator(m);
  bind_sweep(m);
}
