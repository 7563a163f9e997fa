// The controller: tracking (clock) and maneuver regulation (projection) with one set of gains.
#include <pybind11/eigen.h>
#include <pybind11/native_enum.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "strict_arrays.hpp"  // before any use of the Eigen casters

#include "fields.hpp"

#include <memory>
#include <sstream>

#include "manreg/controller.hpp"
#include "manreg/maneuver_model.hpp"

namespace py = pybind11;
using namespace manreg;
using manreg_bind::bind_fields;
using manreg_bind::field;

namespace {

Vec7 as_state(const Eigen::Ref<const Eigen::VectorXd>& z) {
  if (z.size() != 7) {
    std::ostringstream msg;
    msg << "z must have 7 entries [p (3), v (3), psi], got " << z.size();
    throw py::type_error(msg.str());
  }
  return z;
}

// z as numbers: no strings, bools, datetimes or complex (TypeError naming the type).
Eigen::VectorXd state_numbers(const py::object& z) {
  manreg_bind::require_real_array(z);
  try {
    return z.cast<Eigen::VectorXd>();
  } catch (const py::cast_error&) {
    throw py::type_error("z must be 7 numbers [p (3), v (3), psi], got " +
                         std::string(py::str(py::type::of(z).attr("__name__"))));
  }
}

}  // namespace

void bind_controller(py::module_& m) {
  py::native_enum<TimeSource>(m, "TimeSource", "enum.Enum",
                              "Where the controller's reference time comes from.")
      .value("clock", TimeSource::clock, "trajectory tracking: tau = t - t_start")
      .value("projection", TimeSource::projection, "maneuver regulation: tau = pi(z)")
      .value("time_stretch", TimeSource::time_stretch,
             "PX4: tau' = 1 - clamp(e / e_max) while behind, 0 above the error limit")
      .value("leash", TimeSource::leash, "the clock, at most leash_time ahead of pi(z)")
      .value("update_law", TimeSource::update_law,
             "tau' = 1 - mu dV/dtau (Skjetne, Fossen, Kokotovic 2004), bounded")
      .finalize();

  py::native_enum<DisturbanceRejection>(m, "DisturbanceRejection", "enum.Enum",
                                        "How the law rejects steady disturbances "
                                        "(docs/disturbance-rejection.md).")
      .value("paper", DisturbanceRejection::paper, "eqs. 13-14 as printed")
      .value("conditional_integration", DisturbanceRejection::conditional_integration,
             "paper + eta integrates only within integration_band and unsaturated")
      .value("split_integrator", DisturbanceRejection::split_integrator,
             "+ bounded along-path integral of the speed error")
      .value("observer", DisturbanceRejection::observer,
             "+ disturbance observer fed forward, along-path part bounded")
      .finalize();

  using C = ControllerConfig;
  py::class_<C> config(m, "ControllerConfig", "Configuration of a Controller.");
  bind_fields(
      config,
      std::make_tuple(
          field("vehicle", &C::vehicle, "VehicleParams the law inverts"),
          field("gains", &C::gains, "Gains of the tracking loop"),
          field("time_source", &C::time_source, "TimeSource: the clock, the projection, ..."),
          field("projector", &C::projector, "ProjectorOptions of the projection"),
          field("integral_limit", &C::integral_limit,
                "per-axis bound on the integrator state eta, m s"),
          field("project_with_integral", &C::project_with_integral,
                "with PID, project z + S eta (exact minimizer of the full cost)"),
          field("max_thrust", &C::max_thrust,
                "N, limit on the commanded total thrust; 0 = the vehicle's"),
          field("rest_speed", &C::rest_speed,
                "m/s; where the maneuver is at rest tau advances with the clock"),
          field(
              "branch_hysteresis", &C::branch_hysteresis,
              "m; keep the part of the curve until another is closer by the cost of this position "
              "error; 0 = exact argmin"),
          field("max_rewind", &C::max_rewind,
                "s; on a finite maneuver tau never falls more than this behind the furthest tau "
                "reached; inf = pi over the whole curve"),
          field(
              "arrival_radius", &C::arrival_radius,
              "m; within this of the end point, with less path left, a finite maneuver has arrived "
              "and the clock finishes it; 0 = never"),
          field("stretch_xy_error_max", &C::stretch_xy_error_max,
                "m; time_stretch stops tau at this horizontal error (PX4 MPC_XY_ERR_MAX); 0 = no "
                "horizontal stretch"),
          field("stretch_z_error_max", &C::stretch_z_error_max,
                "m; time_stretch stops tau at this vertical error (PX4 MPC_Z_ERR_MAX); 0 = no "
                "vertical stretch"),
          field("leash_time", &C::leash_time, "s; leash: how far tau may run ahead of pi(z)"),
          field("update_gain", &C::update_gain, "update_law: mu in tau' = 1 - mu dV/dtau"),
          field("update_rate_max", &C::update_rate_max,
                "update_law: tau' is clamped to [0, update_rate_max]"),
          field("disturbance_rejection", &C::disturbance_rejection,
                "DisturbanceRejection; paper = the paper's law"),
          field("observer_bandwidth", &C::observer_bandwidth,
                "rad/s, bandwidth of the disturbance observer"),
          field("along_path_limit", &C::along_path_limit,
                "m/s^2, bound on the along-path part of the disturbance feedforward"),
          field("feedforward_limit", &C::feedforward_limit,
                "m/s^2, per-axis bound on the observer's estimate"),
          field("integration_band", &C::integration_band,
                "m; except with paper, the integrators run only within it of p_d(tau) and "
                "unsaturated (inf: no band)")));
  config.def("validate", &C::validate, "Raise ValueError naming a bad field.");

  py::class_<ControlOutput>(m, "ControlOutput", "What one control step writes.")
      .def(py::init<>())
      .def_readonly("command", &ControlOutput::command)
      .def_readonly("tau", &ControlOutput::tau, "reference time used")
      .def_readonly("z_ref", &ControlOutput::z_ref, "z_d(tau)")
      .def_readonly("yaw_setpoint", &ControlOutput::yaw_setpoint,
                    "rad, psi_d(tau): the heading for attitude interfaces")
      .def_readonly("mu", &ControlOutput::mu, "virtual input asked for")
      .def_readonly("mu_applied", &ControlOutput::mu_applied, "virtual input after limits")
      .def_readonly("integral", &ControlOutput::integral, "integrator state eta")
      .def_readonly("feedforward", &ControlOutput::feedforward,
                    "m/s^2, disturbance feedforward f (mu_p -= f)")
      .def_readonly("lyapunov", &ControlOutput::lyapunov, "error in the metric P")
      .def_readonly("projection", &ControlOutput::projection)
      .def_readonly("status", &ControlOutput::status)
      .def("__repr__", [](const ControlOutput& o) {
        std::ostringstream s;
        s << "ControlOutput(tau=" << o.tau << ", thrust=" << o.command.thrust
          << ", roll=" << o.command.roll << ", pitch=" << o.command.pitch
          << ", yaw_rate=" << o.command.yaw_rate << ", status=" << static_cast<unsigned>(o.status)
          << ")";
        return s.str();
      });

  py::class_<Controller>(m, "Controller",
                         "The paper's tracking law and its maneuver-regulation form: the same "
                         "gains, the time source is the clock or the projection pi(z).")
      .def(py::init<Trajectory, const ControllerConfig&>(), py::arg("trajectory"),
           py::arg_v("config", ControllerConfig{}, "ControllerConfig()"))
      .def("reset", py::overload_cast<Real>(&Controller::reset), py::arg("t_start") = 0.0,
           "Restart the maneuver at t_start (clears the integrator; next projection global).")
      .def(
          "reset",
          [](Controller& c, double t_start, const py::object& z) {
            const Eigen::VectorXd values = state_numbers(z);
            if (values.size() != 7)
              throw py::value_error("z must have 7 entries, got " + std::to_string(values.size()));
            return c.reset(t_start, Vec7(values));
          },
          py::arg("t_start"), py::arg("z"),
          "Restart at t_start and project z globally now (at arming), so that the first step "
          "starts warm. Returns the Status (invalid_input for a non-finite z).")
      .def(
          "step",
          [](Controller& c, double t, const py::object& z) {
            ControlOutput out;
            c.step(t, as_state(state_numbers(z)), out);
            return out;
          },
          py::arg("t"), py::arg("z"),
          "One control step from the measured z = [p; v; psi] at time t -> ControlOutput.")
      .def_property("time_source", &Controller::time_source, &Controller::set_time_source)
      .def_property_readonly("config", &Controller::config)
      .def_property_readonly("metric", &Controller::metric)
      .def_property_readonly("trajectory", &Controller::trajectory,
                             py::return_value_policy::reference_internal)
      .def_property_readonly("projector", &Controller::projector,
                             py::return_value_policy::reference_internal)
      .def_property_readonly(
          "reference_rate", [](const Controller& c) { return c.reference_time().rate(); },
          "d tau / dt of the last step")
      .def("remaining_length", &Controller::remaining_length, py::arg("tau"),
           "Path length of a finite maneuver from tau to its end (0 for a periodic one), m.");

  // ---- ManeuverModel: one maneuver shared by any number of Controllers --------------------
  // (Kept apart from the field tables above: the class and the Controller(model) constructor.)
  py::class_<ManeuverModel, std::shared_ptr<ManeuverModel>>(
      m, "ManeuverModel",
      "What is fixed for a maneuver flown with one configuration (trajectory, metric P, the "
      "projector's table, the arc-length table), built once and shared by Controller(model).")
      .def(py::init([](Trajectory trajectory, const ControllerConfig& config) {
             return std::make_shared<ManeuverModel>(std::move(trajectory), config);
           }),
           py::arg("trajectory"), py::arg_v("config", ControllerConfig{}, "ControllerConfig()"))
      .def_property_readonly("config", [](const ManeuverModel& model) { return model.config(); })
      .def_property_readonly("trajectory", &ManeuverModel::trajectory,
                             py::return_value_policy::reference_internal)
      .def("remaining_length", &ManeuverModel::remaining_length, py::arg("tau"),
           "Path length of a finite maneuver from tau to its end (0 for a periodic one), m.");
  py::class_<Controller>(m.attr("Controller"))
      .def(py::init(
               [](std::shared_ptr<ManeuverModel> model) { return Controller(std::move(model)); }),
           py::arg("model"), "One more flight of a shared ManeuverModel: builds no table.");
}
