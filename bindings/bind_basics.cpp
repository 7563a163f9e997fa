// Vehicle parameters, the model, feedback linearization, gains and the metric P.
#include <pybind11/eigen.h>
#include <pybind11/native_enum.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "strict_arrays.hpp"  // before any use of the Eigen casters

#include "fields.hpp"

#include <sstream>

#include "manreg/feedback_linearization.hpp"
#include "manreg/gains.hpp"
#include "manreg/model.hpp"
#include "manreg/status.hpp"
#include "manreg/vehicle.hpp"

namespace py = pybind11;
using namespace manreg;
using manreg_bind::bind_fields;
using manreg_bind::field;

namespace {

template <typename T>
std::string repr_fields(const char* name, std::initializer_list<std::pair<const char*, T>> f) {
  std::ostringstream s;
  s << name << "(";
  bool first = true;
  for (const auto& kv : f) {
    s << (first ? "" : ", ") << kv.first << "=" << kv.second;
    first = false;
  }
  s << ")";
  return s.str();
}

}  // namespace

void bind_basics(py::module_& m) {
  py::native_enum<Status>(m, "Status", "enum.IntFlag",
                          "Flags returned by the real-time calls; several can be set at once.")
      .value("ok", Status::ok)
      .value("thrust_saturated_high", Status::thrust_saturated_high)
      .value("thrust_saturated_low", Status::thrust_saturated_low)
      .value("tilt_saturated", Status::tilt_saturated)
      .value("invalid_input", Status::invalid_input)
      .value("projection_clamped", Status::projection_clamped)
      .value("projection_degenerate", Status::projection_degenerate)
      .value("projection_fallback", Status::projection_fallback)
      .value("projection_not_converged", Status::projection_not_converged)
      .value("integrator_saturated", Status::integrator_saturated)
      .value("reference_at_rest", Status::reference_at_rest)
      .value("rewind_held", Status::rewind_held)
      .value("arrived", Status::arrived)
      .value("non_finite_output", Status::non_finite_output)
      .finalize();
  m.def(
      "failed", [](Status s) { return failed(s); }, py::arg("status"),
      "True when the status is a failure (invalid_input or non_finite_output): the output is "
      "the safe level hover, not the control law's.");

  m.def("wrap_angle", &wrap_angle, py::arg("angle"), "Wrap an angle to (-pi, pi].");

  py::class_<VehicleParams> vehicle(m, "VehicleParams",
                                    "Physical parameters of a vectored-thrust vehicle (SI), "
                                    "Crazyflie 2.x defaults. Checked by validate() and by every "
                                    "constructor that takes one.");
  bind_fields(
      vehicle,
      std::make_tuple(
          field("mass", &VehicleParams::mass, "kg"),
          field("inertia", &VehicleParams::inertia, "principal inertia, kg m^2"),
          field("gravity", &VehicleParams::gravity, "m/s^2"),
          field("arm_length", &VehicleParams::arm_length, "m"),
          field("thrust_to_torque", &VehicleParams::thrust_to_torque,
                "m, yaw torque per newton of motor thrust"),
          field("motor_thrust_min", &VehicleParams::motor_thrust_min, "N per motor"),
          field("motor_thrust_max", &VehicleParams::motor_thrust_max, "N per motor"),
          field("max_tilt", &VehicleParams::max_tilt, "rad, tilt limit of the commands"),
          field("rotor_drag", &VehicleParams::rotor_drag,
                "kg/rad, [k_d, k_d, k_z]: rotor drag per rad/s of rotor speed (simulator; "
                "rotorpy's Crazyflie values)"),
          field("thrust_coefficient", &VehicleParams::thrust_coefficient,
                "N/(rad/s)^2, rotor thrust f = k_eta w^2 (gives the rotor speed for rotor_drag)")));
  vehicle.def_static("crazyflie", &VehicleParams::crazyflie, "Crazyflie 2.x defaults.")
      .def_property_readonly("thrust_min", &VehicleParams::thrust_min, "N, four motors")
      .def_property_readonly("thrust_max", &VehicleParams::thrust_max, "N, four motors")
      .def_property_readonly("hover_thrust", &VehicleParams::hover_thrust, "N, m g")
      .def("validate", &VehicleParams::validate, "Raise ValueError naming a bad field.");

  py::class_<AttitudeCommand>(
      m, "AttitudeCommand", "Command u = [thrust (N), roll (rad), pitch (rad), yaw_rate (rad/s)].")
      .def(py::init([](double thrust, double roll, double pitch, double yaw_rate) {
             return AttitudeCommand{thrust, roll, pitch, yaw_rate};
           }),
           py::arg("thrust") = 0.0, py::arg("roll") = 0.0, py::arg("pitch") = 0.0,
           py::arg("yaw_rate") = 0.0)
      .def_readwrite("thrust", &AttitudeCommand::thrust)
      .def_readwrite("roll", &AttitudeCommand::roll)
      .def_readwrite("pitch", &AttitudeCommand::pitch)
      .def_readwrite("yaw_rate", &AttitudeCommand::yaw_rate)
      .def("as_array", &AttitudeCommand::as_vector, "[thrust, roll, pitch, yaw_rate]")
      .def("__repr__", [](const AttitudeCommand& u) {
        return repr_fields<double>(
            "AttitudeCommand",
            {{"thrust", u.thrust}, {"roll", u.roll}, {"pitch", u.pitch}, {"yaw_rate", u.yaw_rate}});
      });

  m.def(
      "feedback_linearize",
      [](const VehicleParams& vehicle, double yaw, const Vec4& mu) {
        AttitudeCommand u;
        Vec4 applied;
        const Status s = feedback_linearize(vehicle, yaw, mu, u, &applied);
        return py::make_tuple(u, s, applied);
      },
      py::arg("vehicle"), py::arg("yaw"), py::arg("mu"),
      "Virtual input mu = [mu_p (3); mu_psi] -> (AttitudeCommand, Status, mu_applied).\n"
      "Applies the vertical, tilt and thrust limits of `vehicle`; mu_applied is what the "
      "command achieves. Never NaN: non-finite input gives a level hover and "
      "Status.invalid_input.");
  m.def(
      "feedback_linearize_exact",
      [](const VehicleParams& vehicle, double yaw, const Vec4& mu) {
        AttitudeCommand u;
        const Status s = feedback_linearize_exact(vehicle, yaw, mu, u);
        return py::make_tuple(u, s);
      },
      py::arg("vehicle"), py::arg("yaw"), py::arg("mu"),
      "The paper's map without limits (needs mu3 < g) -> (AttitudeCommand, Status).");
  m.def("achieved_virtual_input", &achieved_virtual_input, py::arg("vehicle"), py::arg("yaw"),
        py::arg("command"), "The mu that `command` achieves at `yaw` (inverse map).");

  m.def("rotation_from_rpy", &rotation_from_rpy, py::arg("roll"), py::arg("pitch"), py::arg("yaw"),
        "R = Rz(yaw) Ry(pitch) Rx(roll), body to NED.");
  m.def("rpy_from_rotation", &rpy_from_rotation, py::arg("R"), "[roll, pitch, yaw] of R.");
  m.def("body_z_axis", &body_z_axis, py::arg("roll"), py::arg("pitch"), py::arg("yaw"),
        "R e3 (paper eq. 6); thrust acts along -R e3.");
  m.def("reduced_dynamics", &reduced_dynamics, py::arg("vehicle"), py::arg("x"), py::arg("u"),
        "x' of the reduced model x = [p; v; psi], u = [f; roll; pitch; yaw_rate].");

  py::class_<RigidBodyState>(m, "RigidBodyState", "Full rigid-body state (p, v, R, omega).")
      .def(py::init([](const Vec3& p, const Vec3& v, const Mat3& R, const Vec3& omega) {
             return RigidBodyState{p, v, R, omega};
           }),
           py::arg("p") = Vec3::Zero(), py::arg("v") = Vec3::Zero(),
           py::arg("R") = Mat3::Identity(), py::arg("omega") = Vec3::Zero())
      .def_readwrite("p", &RigidBodyState::p, "position, NED, m")
      .def_readwrite("v", &RigidBodyState::v, "velocity, NED, m/s")
      .def_readwrite("R", &RigidBodyState::R, "body to NED rotation")
      .def_readwrite("omega", &RigidBodyState::omega, "body angular velocity, rad/s")
      .def("linear_state", &linear_state, "z = [p; v; yaw]");
  m.def(
      "rigid_body_dynamics",
      [](const VehicleParams& vehicle, const RigidBodyState& x, double thrust, const Vec3& torque,
         const Vec3& external_force) {
        RigidBodyDerivative d;
        rigid_body_dynamics(vehicle, x, thrust, torque, external_force, d);
        py::dict out;
        out["p_dot"] = d.p_dot;
        out["v_dot"] = d.v_dot;
        out["R_dot"] = d.R_dot;
        out["omega_dot"] = d.omega_dot;
        return out;
      },
      py::arg("vehicle"), py::arg("state"), py::arg("thrust"), py::arg("torque"),
      py::arg("external_force") = Vec3::Zero(),
      "Paper eqs. 1-4: dict with p_dot, v_dot, R_dot, omega_dot.");

  py::class_<Gains> gains(m, "Gains",
                          "Gains of mu_p = a_d - kp e_p - kd e_v - ki eta, mu_psi = psi_d' - kpsi "
                          "e_psi (per-axis kp, kd, ki). Defaults: the Crazyflie firmware "
                          "Mellinger position PID in acceleration units.");
  bind_fields(gains, std::make_tuple(field("kp", &Gains::kp, "1/s^2, per axis"),
                                     field("kd", &Gains::kd, "1/s, per axis"),
                                     field("ki", &Gains::ki, "1/s^3, per axis"),
                                     field("kpsi", &Gains::kpsi, "1/s, yaw")));
  gains.def_static("crazyflie", &Gains::crazyflie, "The default PID gains.")
      .def_static("crazyflie_pd", &Gains::crazyflie_pd,
                  "The default gains without integral action.")
      .def_property_readonly("has_integral", &Gains::has_integral)
      .def("validate", &Gains::validate, "Raise ValueError naming a non-Hurwitz gain.");

  m.def("pd_axis_metric", &pd_axis_metric, py::arg("kp"), py::arg("kd"),
        "P solving A^T P + P A = -I for A = [[0, 1], [-kp, -kd]] (closed form).");
  m.def("pid_axis_metric", &pid_axis_metric, py::arg("kp"), py::arg("kd"), py::arg("ki"),
        "P for A = [[0, 1, 0], [0, 0, 1], [-ki, -kp, -kd]] (closed form).");

  py::class_<LyapunovMetric>(m, "LyapunovMetric", "The metric P of the tracking loop.")
      .def_readonly("P_full", &LyapunovMetric::P_full,
                    "P over [e_p; e_v; e_psi] (7x7), or [eta; e_p; e_v; e_psi] (10x10) with PID")
      .def_readonly("P_z", &LyapunovMetric::P_z, "block on z = [p; v; psi] used by the projection")
      .def_readonly("W", &LyapunovMetric::W, "upper triangular, W^T W = P_z")
      .def_readonly("integral_shift", &LyapunovMetric::integral_shift,
                    "S: with PID the projection minimizes ||z + S eta - z_d(tau)||_{P_z}");
  m.def("lyapunov_metric", &lyapunov_metric, py::arg("gains"),
        "Closed-form P for the gains (ValueError when not Hurwitz).");
}
