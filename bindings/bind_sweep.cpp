// Many flights per call, measured in C++ while they fly, with the GIL released.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "strict_arrays.hpp"  // before any use of the Eigen casters

#include "fields.hpp"

#include <sstream>

#include "manreg/flight_metrics.hpp"

namespace py = pybind11;
using namespace manreg;
using manreg_bind::bind_fields;
using manreg_bind::field;

namespace {

// A controller shared by many FlightSpecs (the Python Controller class has its own holder).
struct ControllerPrototype {
  std::shared_ptr<const Controller> controller;
};

py::dict metrics_dict(const FlightMetrics& m) {
  py::dict d;
  d["peak_speed"] = m.peak_speed;
  d["max_path_distance"] = m.max_path_distance;
  d["mean_path_distance"] = m.mean_path_distance;
  d["thrust_saturated_time"] = m.thrust_saturated_time;
  d["command_saturated_time"] = m.command_saturated_time;
  d["motor_saturated_time"] = m.motor_saturated_time;
  d["tilt_saturated_time"] = m.tilt_saturated_time;
  d["crashed"] = m.crashed;
  d["crash_time"] = m.crash_time;
  d["crash_reason"] = std::string(to_string(m.crash_reason));
  d["reconverge_time"] = m.reconverge_time;
  d["cruise_speed_ratio"] = m.cruise_speed_ratio;
  d["final_speed"] = m.final_speed;
  d["final_reference_speed"] = m.final_reference_speed;
  d["peak_thrust"] = m.peak_thrust;
  d["peak_tilt"] = m.peak_tilt;
  d["duration"] = m.duration;
  d["finished"] = m.finished;
  d["finish_time"] = m.finish_time;
  d["final_tau"] = m.final_tau;
  d["samples"] = m.samples;
  return d;
}

}  // namespace

void bind_sweep(py::module_& m) {
  py::class_<PathDistance, std::shared_ptr<PathDistance>>(
      m, "PathDistance", "Exact distance from points to a polyline (the desired path).")
      .def(py::init([](const py::array_t<double, py::array::c_style | py::array::forcecast>& v) {
             if (v.ndim() != 2 || v.shape(1) != 3)
               throw py::value_error("PathDistance: vertices must be an (m, 3) array");
             return std::make_shared<PathDistance>(v.data(), static_cast<int>(v.shape(0)));
           }),
           py::arg("vertices"))
      .def(
          "distance",
          [](const PathDistance& path, const Vec3& q) {
            int hint = 0;
            return path.distance(q, hint);
          },
          py::arg("point"), "min over the segments of ||point - segment||, m")
      .def_property_readonly("size", &PathDistance::size, "number of vertices");

  using F = FlightMetricsOptions;
  py::class_<F> options(m, "FlightMetricsOptions",
                        "How a flight is measured (metrics.flight_metrics' options).");
  bind_fields(options,
              std::make_tuple(field("t_eval", &F::t_eval, "s, start of the after-release metrics"),
                              field("distance_tolerance", &F::distance_tolerance, "m"),
                              field("speed_tolerance", &F::speed_tolerance, "relative"),
                              field("speed_floor", &F::speed_floor, "m/s"),
                              field("final_window", &F::final_window, "s"),
                              field("finish_radius", &F::finish_radius, "m"),
                              field("sample_every", &F::sample_every,
                                    "physics steps per sample (SimLog log_decimation)")));
  options.def("validate", &F::validate, "Raise ValueError naming a bad field.");

  py::class_<FlightMetrics>(m, "FlightMetrics", "The metrics of one flight (see metrics.py).")
      .def(py::init<>())
      .def_readonly("peak_speed", &FlightMetrics::peak_speed)
      .def_readonly("max_path_distance", &FlightMetrics::max_path_distance)
      .def_readonly("mean_path_distance", &FlightMetrics::mean_path_distance)
      .def_readonly("thrust_saturated_time", &FlightMetrics::thrust_saturated_time)
      .def_readonly("crashed", &FlightMetrics::crashed)
      .def_readonly("reconverge_time", &FlightMetrics::reconverge_time)
      .def_readonly("cruise_speed_ratio", &FlightMetrics::cruise_speed_ratio)
      .def_readonly("finished", &FlightMetrics::finished)
      .def_readonly("finish_time", &FlightMetrics::finish_time)
      .def_readonly("final_tau", &FlightMetrics::final_tau)
      .def_readonly("samples", &FlightMetrics::samples)
      .def("as_dict", &metrics_dict,
           "every metric by its metrics.py name, plus finished, "
           "finish_time, final_tau, samples");

  py::class_<ControllerPrototype, std::shared_ptr<ControllerPrototype>>(
      m, "ControllerPrototype",
      "A Controller built once (projection tables and all) that FlightSpecs copy.")
      .def(py::init([](const Trajectory& trajectory, const ControllerConfig& config) {
             // Its projection tables take milliseconds: other threads fly (or build) meanwhile.
             py::gil_scoped_release release;
             return ControllerPrototype{std::make_shared<const Controller>(trajectory, config)};
           }),
           py::arg("trajectory"), py::arg("config"));

  py::class_<FlightSpec>(m, "FlightSpec", "One flight for fly_batch.")
      .def(py::init([](const Trajectory& trajectory, const ControllerConfig& controller,
                       const SimulatorConfig& simulator,
                       const std::vector<Disturbance>& disturbances,
                       const std::optional<VehicleParams>& true_vehicle,
                       const std::optional<RigidBodyState>& initial_state, double duration,
                       const FlightMetricsOptions& metrics, std::shared_ptr<PathDistance> path,
                       const std::shared_ptr<ControllerPrototype>& prototype) {
             FlightSpec spec{trajectory,    controller, simulator, disturbances,    true_vehicle,
                             initial_state, duration,   metrics,   std::move(path), nullptr};
             if (prototype) spec.prototype = prototype->controller;
             return spec;
           }),
           py::arg("trajectory"), py::kw_only(),
           py::arg_v("controller", ControllerConfig{}, "ControllerConfig()"),
           py::arg_v("simulator", SimulatorConfig{}, "SimulatorConfig()"),
           py::arg("disturbances") = std::vector<Disturbance>{},
           py::arg("true_vehicle") = std::nullopt, py::arg("initial_state") = std::nullopt,
           py::arg("duration") = 20.0,
           py::arg_v("metrics", FlightMetricsOptions{}, "FlightMetricsOptions()"), py::arg("path"),
           py::arg("prototype") = nullptr)
      .def_readonly("duration", &FlightSpec::duration)
      .def_readonly("controller", &FlightSpec::controller)
      .def_readonly("simulator", &FlightSpec::simulator)
      .def_readonly("metrics", &FlightSpec::metrics);

  m.def(
      "fly_batch",
      [](const std::vector<FlightSpec>& specs, int threads) {
        py::gil_scoped_release release;
        return fly_batch(specs, threads);
      },
      py::arg("specs"), py::arg("threads") = 1,
      "Fly every spec (GIL released) on `threads` threads (0: all cores) -> [FlightMetrics], in "
      "spec order, identical whatever the thread count. ValueError names a bad flight before "
      "any flies.");
}
