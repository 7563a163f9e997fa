// The simulator: configuration, disturbances, mixer, attitude loop, rigid body, runs and logs.
#include <pybind11/eigen.h>
#include <pybind11/native_enum.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "strict_arrays.hpp"  // before any use of the Eigen casters

#include "fields.hpp"

#include <cstring>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "manreg/attitude_controller.hpp"
#include "manreg/disturbance.hpp"
#include "manreg/mixer.hpp"
#include "manreg/simulator.hpp"

namespace py = pybind11;
using namespace manreg;
using manreg_bind::bind_fields;
using manreg_bind::field;

namespace {

// A SimLog column as a numpy array (a copy): (n,) or (n, width).
template <typename T>
py::array column(const std::vector<T>& data, py::ssize_t n, py::ssize_t width) {
  std::vector<py::ssize_t> shape{n};
  if (width > 1) shape.push_back(width);
  py::array_t<T> out(shape);
  if (!data.empty()) std::memcpy(out.mutable_data(), data.data(), data.size() * sizeof(T));
  return std::move(out);
}

py::array bool_column(const std::vector<std::uint8_t>& data, py::ssize_t n) {
  py::array_t<bool> out(n);
  auto* dst = out.mutable_data();
  for (py::ssize_t i = 0; i < n; ++i) dst[i] = data[i] != 0;
  return std::move(out);
}

// The columns of SimLog, in as_dict() order: the one list the bindings read.
struct LogColumn {
  const char* name;
  py::array (*read)(const SimLog&);
};

#define MANREG_LOG_COLUMN(member, width)                                       \
  LogColumn {                                                                  \
#member, [](const SimLog& l) { return column(l.member, l.size(), width); } \
  }

const std::vector<LogColumn>& log_columns() {
  static const std::vector<LogColumn> columns{
      MANREG_LOG_COLUMN(t, 1),
      MANREG_LOG_COLUMN(p, 3),
      MANREG_LOG_COLUMN(v, 3),
      MANREG_LOG_COLUMN(rpy, 3),
      MANREG_LOG_COLUMN(omega, 3),
      MANREG_LOG_COLUMN(tau, 1),
      MANREG_LOG_COLUMN(p_ref, 3),
      MANREG_LOG_COLUMN(v_ref, 3),
      MANREG_LOG_COLUMN(yaw_ref, 1),
      MANREG_LOG_COLUMN(thrust_cmd, 1),
      MANREG_LOG_COLUMN(roll_cmd, 1),
      MANREG_LOG_COLUMN(pitch_cmd, 1),
      MANREG_LOG_COLUMN(yaw_rate_cmd, 1),
      MANREG_LOG_COLUMN(thrust, 1),
      MANREG_LOG_COLUMN(motor_forces, 4),
      LogColumn{"motor_saturated",
                [](const SimLog& l) { return bool_column(l.motor_saturated, l.size()); }},
      MANREG_LOG_COLUMN(status, 1),
      MANREG_LOG_COLUMN(projection_status, 1),
      MANREG_LOG_COLUMN(lyapunov, 1),
      MANREG_LOG_COLUMN(disturbance_force, 3),
      MANREG_LOG_COLUMN(payload_position, 3),
      MANREG_LOG_COLUMN(thread_tension, 1)};
  return columns;
}

#undef MANREG_LOG_COLUMN

std::vector<std::string> log_keys() {
  std::vector<std::string> keys;
  for (const auto& c : log_columns()) keys.emplace_back(c.name);
  return keys;
}

py::array log_column(const SimLog& log, const std::string& key) {
  for (const auto& c : log_columns())
    if (key == c.name) return c.read(log);
  throw py::key_error("SimLog has no column '" + key + "'");
}

py::dict log_dict(const SimLog& log) {
  py::dict d;
  for (const auto& c : log_columns()) d[c.name] = c.read(log);
  return d;
}

std::string fspath(const py::object& path) {
  return py::str(py::module_::import("os").attr("fspath")(path)).cast<std::string>();
}

// d[key] as T, or a ValueError naming the key and what was given (not pybind11's
// "Unable to cast ... to C++ type '?'").
template <typename T>
T dict_field(const py::dict& d, const char* key, const char* expected) {
  const py::object value = d[key];
  try {
    return value.cast<T>();
  } catch (const py::cast_error&) {
  }
  std::string given;
  try {
    given = py::str(py::repr(value)).cast<std::string>();
  } catch (const py::error_already_set&) {
    given = "?";
  }
  if (given.size() > 80) given = given.substr(0, 77) + "...";
  throw py::value_error(std::string("initial_state['") + key + "'] must be " + expected + ", got " +
                        given + " (" + std::string(py::str(py::type::of(value).attr("__name__"))) +
                        ")");
}

Vec3 dict_vec3(const py::dict& d, const char* key, const Vec3& fallback) {
  if (!d.contains(key)) return fallback;
  return dict_field<Vec3>(d, key, "3 numbers");
}

// A RigidBodyState, or a dict with p, v, omega and either R (3x3) or rpy.
RigidBodyState state_from(const py::object& obj) {
  if (py::isinstance<RigidBodyState>(obj)) return obj.cast<RigidBodyState>();
  if (!py::isinstance<py::dict>(obj))
    throw py::type_error(
        "initial_state must be a RigidBodyState or a dict with p, v, R (or rpy), omega");
  const py::dict d = obj.cast<py::dict>();
  for (const auto& item : d) {
    const std::string key = py::str(item.first).cast<std::string>();
    if (key != "p" && key != "v" && key != "R" && key != "rpy" && key != "omega")
      throw py::value_error("initial_state: unknown key '" + key +
                            "' (expected p, v, R or rpy, omega)");
  }
  if (d.contains("R") && d.contains("rpy"))
    throw py::value_error("initial_state: give R or rpy, not both");
  RigidBodyState x;
  x.p = dict_vec3(d, "p", x.p);
  x.v = dict_vec3(d, "v", x.v);
  x.omega = dict_vec3(d, "omega", x.omega);
  if (d.contains("R")) x.R = dict_field<Mat3>(d, "R", "a 3x3 rotation matrix");
  if (d.contains("rpy")) {
    const Vec3 rpy = dict_field<Vec3>(d, "rpy", "3 angles [roll, pitch, yaw] in rad");
    x.R = rotation_from_rpy(rpy[0], rpy[1], rpy[2]);
  }
  return x;
}

// The Simulator as Python holds it: `busy` while run() has released the GIL. Every access
// to it checks the flag with the GIL held, so two threads never touch its state at once.
struct PySimulator : Simulator {
  explicit PySimulator(Simulator&& s) : Simulator(std::move(s)) {}
  bool busy = false;
  void require_idle() const {
    if (busy) throw std::runtime_error("Simulator is in use by another thread");
  }
};

// Marks the simulator busy for the scope; RuntimeError if it already is.
struct InUse {
  explicit InUse(PySimulator& s) : sim(s) {
    sim.require_idle();
    sim.busy = true;
  }
  ~InUse() { sim.busy = false; }
  InUse(const InUse&) = delete;
  InUse& operator=(const InUse&) = delete;
  PySimulator& sim;
};

}  // namespace

void bind_simulator(py::module_& m) {
  // ---- onboard loops -------------------------------------------------------------------
  using AG = AttitudeGains;
  py::class_<AG> attitude_gains(
      m, "AttitudeGains",
      "Gains of the onboard cascaded attitude loop (SI): angle PI (roll, pitch) -> Euler-rate "
      "setpoint, rate PID (x, y, z) -> angular acceleration, torque = I alpha + omega x I omega. "
      "Defaults: the crazyflie-firmware PID attitude controller converted to SI (see "
      "attitude_controller.hpp for the derivation).");
  bind_fields(
      attitude_gains,
      std::make_tuple(field("attitude_kp", &AG::attitude_kp, "1/s, [roll, pitch]"),
                      field("attitude_ki", &AG::attitude_ki, "1/s^2, [roll, pitch]"),
                      field("attitude_integral_limit", &AG::attitude_integral_limit, "rad s"),
                      field("rate_kp", &AG::rate_kp, "1/s, body [x, y, z]"),
                      field("rate_ki", &AG::rate_ki, "1/s^2"),
                      field("rate_kd", &AG::rate_kd, "dimensionless, on the measured rate"),
                      field("rate_integral_limit", &AG::rate_integral_limit, "rad")));
  attitude_gains.def_static("crazyflie", &AG::crazyflie, "The defaults.")
      .def("validate", &AG::validate, "Raise ValueError naming a bad gain.");

  py::class_<AttitudeOutput>(m, "AttitudeOutput", "What one attitude-loop step writes.")
      .def(py::init<>())
      .def_readonly("thrust", &AttitudeOutput::thrust, "N")
      .def_readonly("torque", &AttitudeOutput::torque, "N m, body")
      .def_readonly("rate_setpoint", &AttitudeOutput::rate_setpoint, "rad/s, body")
      .def_readonly("angular_acceleration", &AttitudeOutput::angular_acceleration,
                    "rad/s^2 asked for")
      .def_readonly("valid", &AttitudeOutput::valid, "False: non-finite input, zero torque");

  py::class_<AttitudeController>(
      m, "AttitudeController", "The onboard attitude/rate loop at a fixed rate (Crazyflie style).")
      .def(py::init<const VehicleParams&, const AttitudeGains&, double>(),
           py::arg("vehicle") = VehicleParams{}, py::arg("gains") = AttitudeGains{},
           py::arg("rate") = 500.0,
           "ValueError for bad gains or a rate loop too fast for `rate` (Hz).")
      .def("reset", &AttitudeController::reset, "Clear the integrators.")
      .def(
          "step",
          [](AttitudeController& c, const Vec3& rpy, const Vec3& omega,
             const AttitudeCommand& command) {
            AttitudeOutput out;
            c.step(rpy, omega, command, out);
            return out;
          },
          py::arg("rpy"), py::arg("omega"), py::arg("command"),
          "One loop from the measured [roll, pitch, yaw] and body rate -> AttitudeOutput.")
      .def_property_readonly("gains", &AttitudeController::gains)
      .def_property_readonly("period", &AttitudeController::period, "s");

  py::native_enum<MixerStatus>(m, "MixerStatus", "enum.IntFlag",
                               "What the mixer's clipping gave up.")
      .value("ok", MixerStatus::ok)
      .value("roll_pitch_scaled", MixerStatus::roll_pitch_scaled)
      .value("yaw_reduced", MixerStatus::yaw_reduced)
      .value("thrust_lowered", MixerStatus::thrust_lowered)
      .value("thrust_raised", MixerStatus::thrust_raised)
      .value("invalid_input", MixerStatus::invalid_input)
      .finalize();

  py::class_<MixerOutput>(m, "MixerOutput", "Motor forces and the wrench they give.")
      .def(py::init<>())
      .def_readonly("forces", &MixerOutput::forces, "N per motor, M1..M4")
      .def_readonly("wrench", &MixerOutput::wrench, "[thrust, tau_x, tau_y, tau_z]")
      .def_readonly("status", &MixerOutput::status)
      .def_property_readonly("saturated", &MixerOutput::saturated);

  py::class_<Mixer>(
      m, "Mixer",
      "Crazyflie X mixer (FRD body; M1 front-right, M2 back-right, M3 back-left, M4 "
      "front-left) with per-motor limits. Clipping priority: roll/pitch, yaw, thrust.")
      .def(py::init<const VehicleParams&>(), py::arg("vehicle") = VehicleParams{})
      .def("wrench_from_forces", &Mixer::wrench_from_forces, py::arg("forces"),
           "[thrust, tau_x, tau_y, tau_z] of four motor forces (exact).")
      .def("forces_from_wrench", &Mixer::forces_from_wrench, py::arg("wrench"),
           "The exact inverse, no limits.")
      .def(
          "mix",
          [](const Mixer& mixer, double thrust, const Vec3& torque) {
            MixerOutput out;
            mixer.mix(thrust, torque, out);
            return out;
          },
          py::arg("thrust"), py::arg("torque"), "Motor forces within the limits -> MixerOutput.")
      .def_property_readonly("vehicle", &Mixer::vehicle);

  py::class_<RigidBody>(
      m, "RigidBody",
      "The rigid body alone, RK4 on a unit quaternion: p' = v, v' = g e3 - (f/m) R e3 "
      "+ F/m, R' = R hat(omega), omega' = I^-1 (tau - omega x I omega).")
      .def(py::init<const VehicleParams&>(), py::arg("vehicle") = VehicleParams{})
      .def("set_state", &RigidBody::set_state, py::arg("state"))
      .def("state", &RigidBody::state, "The RigidBodyState now.")
      .def("step", &RigidBody::step, py::arg("dt"), py::arg("thrust"), py::arg("torque"),
           py::arg("external_force") = Vec3::Zero(),
           "One RK4 step with constant thrust (N), body torque (N m) and inertial force (N).")
      .def("angular_momentum", &RigidBody::angular_momentum, "R I omega (inertial)")
      .def("rotational_energy", &RigidBody::rotational_energy, "omega^T I omega / 2");

  // ---- configuration -------------------------------------------------------------------
  using SC = SimulatorConfig;
  py::class_<SC> sim_config(m, "SimulatorConfig",
                            "Rates, motors, crash limits, mocap measurement model, logging. "
                            "Checked at construction (ValueError naming the field).");
  bind_fields(
      sim_config,
      std::make_tuple(
          field("physics_rate", &SC::physics_rate, "Hz (RK4 step)"),
          field("attitude_rate", &SC::attitude_rate, "Hz, divides physics_rate"),
          field("controller_rate", &SC::controller_rate, "Hz, divides physics_rate"),
          field("motor_time_constant", &SC::motor_time_constant, "s, 0 = no lag"),
          field("floor_altitude", &SC::floor_altitude, "m; crash when -p3 < it"),
          field("max_tilt_crash", &SC::max_tilt_crash, "rad; crash beyond this tilt"),
          field("max_distance", &SC::max_distance,
                "m; crash (out_of_bounds) when |p| is beyond it"),
          field("max_speed", &SC::max_speed, "m/s; crash (out_of_bounds) when |v| is beyond it"),
          field("position_noise", &SC::position_noise, "m, std"),
          field("velocity_noise", &SC::velocity_noise, "m/s, std"),
          field("attitude_noise", &SC::attitude_noise, "rad, std of the mocap yaw"),
          field("latency", &SC::latency, "s, mocap delay, a multiple of the physics step"),
          field("seed", &SC::seed, "measurement noise seed"),
          field("log_decimation", &SC::log_decimation, "log every N physics steps"),
          field("stop_on_crash", &SC::stop_on_crash, "end the run at a crash"),
          field("rotor_drag", &SC::rotor_drag,
                "rotor drag -R D R^T (v - v_air) on the vehicle (VehicleParams.rotor_drag); the "
                "winds act through it"),
          field("controller_start", &SC::controller_start,
                "s; hover at p_d(0) before, the maneuver controller (restarted) from it on"),
          field("attitude_gains", &SC::attitude_gains, "AttitudeGains of the onboard loop")));
  sim_config.def("validate", &SC::validate, "Raise ValueError naming a bad field.");

  // ---- disturbances --------------------------------------------------------------------
  py::class_<Hold> hold(m, "Hold",
                        "A stiff hand: spring-damper toward `point` (None: the position when the "
                        "hold starts), velocity and body-rate damping, force magnitude limited; "
                        "active for start <= t < end, then released.");
  bind_fields(hold, std::make_tuple(field("start", &Hold::start, "s"),
                                    field("end", &Hold::end, "s (inf: never released)"),
                                    field("point", &Hold::point, "NED m, or None"),
                                    field("stiffness", &Hold::stiffness, "N/m"),
                                    field("damping", &Hold::damping, "N s/m"),
                                    field("angular_damping", &Hold::angular_damping, "N m s"),
                                    field("force_limit", &Hold::force_limit, "N")));
  hold.def("validate", &Hold::validate, "Raise ValueError naming a bad field.");

  py::class_<Payload> payload(m, "Payload",
                              "A box on the floor (Coulomb friction, static = kinetic) dragged "
                              "through a thread tied to the vehicle: slack, or taut as a stiff "
                              "unilateral spring-damper (tension >= 0). box_position None: on the "
                              "floor right below the vehicle at reset.");
  bind_fields(payload,
              std::make_tuple(
                  field("mass", &Payload::mass, "kg"),
                  field("friction_coefficient", &Payload::friction_coefficient, "static = kinetic"),
                  field("thread_length", &Payload::thread_length, "m"),
                  field("box_position", &Payload::box_position, "NED m, or None"),
                  field("floor_altitude", &Payload::floor_altitude, "m"),
                  field("thread_stiffness", &Payload::thread_stiffness, "N/m when taut"),
                  field("thread_damping_ratio", &Payload::thread_damping_ratio,
                        "of the taut thread's box-vehicle mode")));
  payload.def("validate", &Payload::validate, "Raise ValueError naming a bad field.");

  py::class_<Wind> wind(m, "Wind",
                        "Air velocity = mean + gusts (per axis an Ornstein-Uhlenbeck process, std "
                        "gust_intensity, correlation time length_scale / max(|mean|, 1 m/s), "
                        "seeded); force = drag_coefficient (air velocity - vehicle velocity).");
  bind_fields(wind, std::make_tuple(field("mean", &Wind::mean, "m/s NED"),
                                    field("gust_intensity", &Wind::gust_intensity, "m/s, std"),
                                    field("length_scale", &Wind::length_scale, "m"),
                                    field("seed", &Wind::seed, "gust seed"),
                                    field("drag_coefficient", &Wind::drag_coefficient, "N s/m")));
  wind.def("validate", &Wind::validate, "Raise ValueError naming a bad field.");

  py::class_<ModelMismatch> mismatch(m, "ModelMismatch",
                                     "The true vehicle vs the controllers' model: mass scaled "
                                     "(same inertia), motor thrust scaled, measured attitude "
                                     "biased [roll, pitch, yaw].");
  bind_fields(
      mismatch,
      std::make_tuple(
          field("mass_scale", &ModelMismatch::mass_scale, "true mass / model mass"),
          field("thrust_scale", &ModelMismatch::thrust_scale, "true motor thrust / commanded"),
          field("attitude_bias", &ModelMismatch::attitude_bias, "rad")));
  mismatch.def("validate", &ModelMismatch::validate, "Raise ValueError naming a bad field.");

  // ---- log -------------------------------------------------------------------------------
  py::class_<SimLog>(m, "SimLog",
                     "Time series of a run. Row k: the state at t[k] and what was applied over the "
                     "next physics step; a crash adds a last row at the crash.")
      .def("as_dict", &log_dict, "dict of numpy arrays (copies), n samples each.")
      .def("__getitem__", &log_column, py::arg("key"), "One column as a numpy array.")
      .def("__len__", &SimLog::size)
      .def(
          "keys", [](const SimLog&) { return log_keys(); }, "The column names of as_dict().")
      .def_readonly("crashed", &SimLog::crashed)
      .def_readonly("crash_time", &SimLog::crash_time, "s, nan if none")
      .def_property_readonly(
          "crash_reason", [](const SimLog& l) { return std::string(to_string(l.crash_reason)); },
          "'', 'floor', 'tilt', 'non_finite' or 'out_of_bounds'")
      .def(
          "to_npz",
          [](const SimLog& log, const py::object& path) {
            const std::string target = fspath(path);
            // numpy.savez writes <dir>.npz beside a directory: refuse it instead.
            if (py::module_::import("os").attr("path").attr("isdir")(target).cast<bool>()) {
              const std::string msg =
                  "SimLog.to_npz: '" + target + "' is a directory; give a file name";
              PyErr_SetString(PyExc_IsADirectoryError, msg.c_str());
              throw py::error_already_set();
            }
            py::dict d = log_dict(log);
            d["crashed"] = py::bool_(log.crashed);
            d["crash_time"] = py::float_(log.crash_time);
            d["crash_reason"] = py::str(to_string(log.crash_reason));
            py::module_::import("numpy").attr("savez")(target, **d);
          },
          py::arg("path"),
          "Save the columns (and crashed, crash_time, crash_reason) with numpy.savez.")
      .def(
          "to_csv", [](const SimLog& log, const py::object& path) { log.write_csv(fspath(path)); },
          py::arg("path"),
          "Write a CSV: a header line (t, p_x, p_y, p_z, ..., see csv_columns), one row per "
          "sample.")
      .def_static("csv_columns", &SimLog::csv_columns, "The CSV header, in order.");

  // ---- simulator -------------------------------------------------------------------------
  py::class_<PySimulator>(
      m, "Simulator",
      "Closed-loop Crazyflie simulation: RK4 rigid body at physics_rate, motors, the "
      "onboard attitude loop at attitude_rate, the outer Controller at controller_rate "
      "(zero-order hold), mocap measurements, disturbances, crash detection.\n"
      "Not thread-safe: run() releases the GIL, and while it runs any other call on "
      "the same Simulator (from another thread) raises RuntimeError. Use one "
      "Simulator per thread.")
      .def(py::init([](const Trajectory& trajectory, const ControllerConfig& controller_config,
                       SimulatorConfig config, const std::vector<Disturbance>& disturbances,
                       const std::optional<VehicleParams>& vehicle,
                       const std::optional<double>& controller_start) {
             if (controller_start) config.controller_start = *controller_start;
             return PySimulator(
                 Simulator(trajectory, controller_config, config, disturbances, vehicle));
           }),
           py::arg("trajectory"),
           py::arg_v("controller_config", ControllerConfig{}, "ControllerConfig()"),
           py::arg_v("config", SimulatorConfig{}, "SimulatorConfig()"),
           py::arg_v("disturbances", std::vector<Disturbance>{}, "[]"),
           py::arg("vehicle") = py::none(), py::kw_only(), py::arg("controller_start") = py::none(),
           "`vehicle`: the true vehicle (None: controller_config.vehicle). `disturbances`: a list "
           "of "
           "Hold, Payload, Wind, ModelMismatch. `controller_start` overrides "
           "config.controller_start. "
           "ValueError for any bad configuration, naming it.")
      .def(
          "reset",
          [](PySimulator& sim, const py::object& initial_state) {
            const InUse guard(sim);
            if (initial_state.is_none()) {
              sim.reset();
            } else {
              sim.reset(state_from(initial_state));
            }
          },
          py::arg("initial_state") = py::none(),
          "Back to t = 0. initial_state: a RigidBodyState or a dict with p, v, omega and R or rpy "
          "(missing keys: zero, identity); None: at rest, level, at p_d(0) with yaw psi_d(0).")
      .def(
          "run",
          [](PySimulator& sim, double duration) {
            const InUse guard(sim);  // taken with the GIL held, released after it is back
            SimLog log;
            {
              py::gil_scoped_release release;
              sim.run(duration, log);
            }
            return log;
          },
          py::arg("duration"),
          "Advance `duration` seconds (or until a crash stops it) from where it is -> SimLog. "
          "Releases the GIL; RuntimeError if the Simulator is already in use by another thread.")
      .def(
          "step",
          [](PySimulator& s) {
            const InUse guard(s);
            return s.step();
          },
          "One physics step, not logged; False once a crash stopped the run.")
      .def_property_readonly(
          "time",
          [](const PySimulator& s) {
            s.require_idle();
            return s.time();
          },
          "s")
      .def_property_readonly(
          "state",
          [](const PySimulator& s) {
            s.require_idle();
            return s.state();
          },
          "RigidBodyState now")
      .def_property_readonly(
          "motor_forces",
          [](const PySimulator& s) {
            s.require_idle();
            return Vec4(s.motor_forces());
          },
          "N per motor, now")
      .def_property_readonly(
          "control_output",
          [](const PySimulator& s) {
            s.require_idle();
            return s.control_output();
          },
          "the outer loop's last output")
      .def_property_readonly("crashed",
                             [](const PySimulator& s) {
                               s.require_idle();
                               return s.crashed();
                             })
      .def_property_readonly("crash_time",
                             [](const PySimulator& s) {
                               s.require_idle();
                               return s.crash_time();
                             })
      .def_property_readonly("crash_reason",
                             [](const PySimulator& s) {
                               s.require_idle();
                               return std::string(to_string(s.crash_reason()));
                             })
      .def_property_readonly("stopped",
                             [](const PySimulator& s) {
                               s.require_idle();
                               return s.stopped();
                             })
      .def_property_readonly("config", [](const PySimulator& s) { return s.config(); })
      .def_property_readonly(
          "true_vehicle", [](const PySimulator& s) { return s.true_vehicle(); },
          "the physics (mass scaled)")
      .def_property_readonly(
          "controller",
          [](const PySimulator& s) -> const Controller& {
            s.require_idle();
            return s.controller();
          },
          py::return_value_policy::reference_internal);
}
