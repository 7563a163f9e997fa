// The simulator: configuration, disturbances, mixer, attitude loop, rigid body, runs and logs.
#include <pybind11/eigen.h>
#include <pybind11/native_enum.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "strict_arrays.hpp"  // before any use of the Eigen casters

#include <cstring>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "manreg/attitude_controller.hpp"
#include "manreg/disturbance.hpp"
#include "manreg/mixer.hpp"
#include "manreg/simulator.hpp"

namespace py = pybind11;
using namespace manreg;

namespace {

std::string vec_str(const Eigen::Ref<const Eigen::VectorXd>& v) {
  std::ostringstream s;
  s << "[";
  for (Eigen::Index i = 0; i < v.size(); ++i) s << (i ? ", " : "") << v[i];
  s << "]";
  return s.str();
}

std::string opt_str(const std::optional<Vec3>& v) { return v ? vec_str(*v) : "None"; }

template <typename T>
T validated(T value) {
  value.validate();
  return value;
}

// Columns of a SimLog as numpy arrays (copies): (n,) or (n, width).
template <typename T>
py::array column(const std::vector<T>& data, py::ssize_t n, py::ssize_t width) {
  std::vector<py::ssize_t> shape{n};
  if (width > 1) shape.push_back(width);
  py::array_t<T> out(shape);
  if (!data.empty()) std::memcpy(out.mutable_data(), data.data(), data.size() * sizeof(T));
  return std::move(out);
}

const std::vector<std::string>& log_keys() {
  static const std::vector<std::string> keys{
      "t", "p", "v", "rpy", "omega", "tau", "p_ref", "v_ref", "yaw_ref", "thrust_cmd", "roll_cmd",
      "pitch_cmd", "yaw_rate_cmd", "thrust", "motor_forces", "motor_saturated", "status",
      "projection_status", "lyapunov", "disturbance_force", "payload_position", "thread_tension"};
  return keys;
}

py::array log_column(const SimLog& log, const std::string& key) {
  const py::ssize_t n = log.size();
  if (key == "t") return column(log.t, n, 1);
  if (key == "p") return column(log.p, n, 3);
  if (key == "v") return column(log.v, n, 3);
  if (key == "rpy") return column(log.rpy, n, 3);
  if (key == "omega") return column(log.omega, n, 3);
  if (key == "tau") return column(log.tau, n, 1);
  if (key == "p_ref") return column(log.p_ref, n, 3);
  if (key == "v_ref") return column(log.v_ref, n, 3);
  if (key == "yaw_ref") return column(log.yaw_ref, n, 1);
  if (key == "thrust_cmd") return column(log.thrust_cmd, n, 1);
  if (key == "roll_cmd") return column(log.roll_cmd, n, 1);
  if (key == "pitch_cmd") return column(log.pitch_cmd, n, 1);
  if (key == "yaw_rate_cmd") return column(log.yaw_rate_cmd, n, 1);
  if (key == "thrust") return column(log.thrust, n, 1);
  if (key == "motor_forces") return column(log.motor_forces, n, 4);
  if (key == "motor_saturated") {
    py::array_t<bool> out(n);
    auto* dst = out.mutable_data();
    for (py::ssize_t i = 0; i < n; ++i) dst[i] = log.motor_saturated[i] != 0;
    return std::move(out);
  }
  if (key == "status") return column(log.status, n, 1);
  if (key == "projection_status") return column(log.projection_status, n, 1);
  if (key == "lyapunov") return column(log.lyapunov, n, 1);
  if (key == "disturbance_force") return column(log.disturbance_force, n, 3);
  if (key == "payload_position") return column(log.payload_position, n, 3);
  if (key == "thread_tension") return column(log.thread_tension, n, 1);
  throw py::key_error("SimLog has no column '" + key + "'");
}

py::dict log_dict(const SimLog& log) {
  py::dict d;
  for (const auto& key : log_keys()) d[py::str(key)] = log_column(log, key);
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
                        given + " (" + std::string(py::str(py::type::of(value).attr("__name__"))) + ")");
}

Vec3 dict_vec3(const py::dict& d, const char* key, const Vec3& fallback) {
  if (!d.contains(key)) return fallback;
  return dict_field<Vec3>(d, key, "3 numbers");
}

// A RigidBodyState, or a dict with p, v, omega and either R (3x3) or rpy.
RigidBodyState state_from(const py::object& obj) {
  if (py::isinstance<RigidBodyState>(obj)) return obj.cast<RigidBodyState>();
  if (!py::isinstance<py::dict>(obj))
    throw py::type_error("initial_state must be a RigidBodyState or a dict with p, v, R (or rpy), omega");
  const py::dict d = obj.cast<py::dict>();
  for (const auto& item : d) {
    const std::string key = py::str(item.first).cast<std::string>();
    if (key != "p" && key != "v" && key != "R" && key != "rpy" && key != "omega")
      throw py::value_error("initial_state: unknown key '" + key + "' (expected p, v, R or rpy, omega)");
  }
  if (d.contains("R") && d.contains("rpy")) throw py::value_error("initial_state: give R or rpy, not both");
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
  py::class_<AttitudeGains>(
      m, "AttitudeGains",
      "Gains of the onboard cascaded attitude loop (SI): angle PI (roll, pitch) -> Euler-rate "
      "setpoint, rate PID (x, y, z) -> angular acceleration, torque = I alpha + omega x I omega. "
      "Defaults: the crazyflie-firmware PID attitude controller converted to SI (see "
      "attitude_controller.hpp for the derivation).")
      .def(py::init([](const Vec2& attitude_kp, const Vec2& attitude_ki, const Vec2& attitude_integral_limit,
                       const Vec3& rate_kp, const Vec3& rate_ki, const Vec3& rate_kd,
                       const Vec3& rate_integral_limit) {
             AttitudeGains g;
             g.attitude_kp = attitude_kp;
             g.attitude_ki = attitude_ki;
             g.attitude_integral_limit = attitude_integral_limit;
             g.rate_kp = rate_kp;
             g.rate_ki = rate_ki;
             g.rate_kd = rate_kd;
             g.rate_integral_limit = rate_integral_limit;
             return validated(g);
           }),
           py::kw_only(), py::arg("attitude_kp") = AttitudeGains{}.attitude_kp,
           py::arg("attitude_ki") = AttitudeGains{}.attitude_ki,
           py::arg("attitude_integral_limit") = AttitudeGains{}.attitude_integral_limit,
           py::arg("rate_kp") = AttitudeGains{}.rate_kp, py::arg("rate_ki") = AttitudeGains{}.rate_ki,
           py::arg("rate_kd") = AttitudeGains{}.rate_kd,
           py::arg("rate_integral_limit") = AttitudeGains{}.rate_integral_limit)
      .def_static("crazyflie", &AttitudeGains::crazyflie, "The defaults.")
      .def_readwrite("attitude_kp", &AttitudeGains::attitude_kp, "1/s, [roll, pitch]")
      .def_readwrite("attitude_ki", &AttitudeGains::attitude_ki, "1/s^2, [roll, pitch]")
      .def_readwrite("attitude_integral_limit", &AttitudeGains::attitude_integral_limit, "rad s")
      .def_readwrite("rate_kp", &AttitudeGains::rate_kp, "1/s, body [x, y, z]")
      .def_readwrite("rate_ki", &AttitudeGains::rate_ki, "1/s^2")
      .def_readwrite("rate_kd", &AttitudeGains::rate_kd, "dimensionless, on the measured rate")
      .def_readwrite("rate_integral_limit", &AttitudeGains::rate_integral_limit, "rad")
      .def("validate", &AttitudeGains::validate, "Raise ValueError naming a bad gain.")
      .def("__repr__", [](const AttitudeGains& g) {
        return "AttitudeGains(attitude_kp=" + vec_str(g.attitude_kp) + ", attitude_ki=" + vec_str(g.attitude_ki) +
               ", rate_kp=" + vec_str(g.rate_kp) + ", rate_ki=" + vec_str(g.rate_ki) +
               ", rate_kd=" + vec_str(g.rate_kd) + ")";
      });

  py::class_<AttitudeOutput>(m, "AttitudeOutput", "What one attitude-loop step writes.")
      .def(py::init<>())
      .def_readonly("thrust", &AttitudeOutput::thrust, "N")
      .def_readonly("torque", &AttitudeOutput::torque, "N m, body")
      .def_readonly("rate_setpoint", &AttitudeOutput::rate_setpoint, "rad/s, body")
      .def_readonly("angular_acceleration", &AttitudeOutput::angular_acceleration, "rad/s^2 asked for")
      .def_readonly("valid", &AttitudeOutput::valid, "False: non-finite input, zero torque");

  py::class_<AttitudeController>(m, "AttitudeController",
                                 "The onboard attitude/rate loop at a fixed rate (Crazyflie style).")
      .def(py::init<const VehicleParams&, const AttitudeGains&, double>(), py::arg("vehicle") = VehicleParams{},
           py::arg("gains") = AttitudeGains{}, py::arg("rate") = 500.0,
           "ValueError for bad gains or a rate loop too fast for `rate` (Hz).")
      .def("reset", &AttitudeController::reset, "Clear the integrators.")
      .def(
          "step",
          [](AttitudeController& c, const Vec3& rpy, const Vec3& omega, const AttitudeCommand& command) {
            AttitudeOutput out;
            c.step(rpy, omega, command, out);
            return out;
          },
          py::arg("rpy"), py::arg("omega"), py::arg("command"),
          "One loop from the measured [roll, pitch, yaw] and body rate -> AttitudeOutput.")
      .def_property_readonly("gains", &AttitudeController::gains)
      .def_property_readonly("period", &AttitudeController::period, "s");

  py::native_enum<MixerStatus>(m, "MixerStatus", "enum.IntFlag", "What the mixer's clipping gave up.")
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

  py::class_<Mixer>(m, "Mixer",
                    "Crazyflie X mixer (FRD body; M1 front-right, M2 back-right, M3 back-left, M4 "
                    "front-left) with per-motor limits. Clipping priority: roll/pitch, yaw, thrust.")
      .def(py::init<const VehicleParams&>(), py::arg("vehicle") = VehicleParams{})
      .def("wrench_from_forces", &Mixer::wrench_from_forces, py::arg("forces"),
           "[thrust, tau_x, tau_y, tau_z] of four motor forces (exact).")
      .def("forces_from_wrench", &Mixer::forces_from_wrench, py::arg("wrench"), "The exact inverse, no limits.")
      .def(
          "mix",
          [](const Mixer& mixer, double thrust, const Vec3& torque) {
            MixerOutput out;
            mixer.mix(thrust, torque, out);
            return out;
          },
          py::arg("thrust"), py::arg("torque"), "Motor forces within the limits -> MixerOutput.")
      .def_property_readonly("vehicle", &Mixer::vehicle);

  py::class_<RigidBody>(m, "RigidBody",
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
  const SimulatorConfig dc{};
  py::class_<SimulatorConfig>(m, "SimulatorConfig",
                              "Rates, motors, crash limits, mocap measurement model, logging. "
                              "Checked at construction (ValueError naming the field).")
      .def(py::init([](double physics_rate, double attitude_rate, double controller_rate,
                       double motor_time_constant, double floor_altitude, double max_tilt_crash,
                       double max_distance, double max_speed, double position_noise, double velocity_noise, double attitude_noise, double latency,
                       std::uint64_t seed, int log_decimation, bool stop_on_crash, double controller_start,
                       const AttitudeGains& attitude_gains) {
             SimulatorConfig c;
             c.physics_rate = physics_rate;
             c.attitude_rate = attitude_rate;
             c.controller_rate = controller_rate;
             c.motor_time_constant = motor_time_constant;
             c.floor_altitude = floor_altitude;
             c.max_tilt_crash = max_tilt_crash;
             c.max_distance = max_distance;
             c.max_speed = max_speed;
             c.position_noise = position_noise;
             c.velocity_noise = velocity_noise;
             c.attitude_noise = attitude_noise;
             c.latency = latency;
             c.seed = seed;
             c.log_decimation = log_decimation;
             c.stop_on_crash = stop_on_crash;
             c.controller_start = controller_start;
             c.attitude_gains = attitude_gains;
             return validated(c);
           }),
           py::kw_only(), py::arg("physics_rate") = dc.physics_rate, py::arg("attitude_rate") = dc.attitude_rate,
           py::arg("controller_rate") = dc.controller_rate,
           py::arg("motor_time_constant") = dc.motor_time_constant,
           py::arg("floor_altitude") = dc.floor_altitude, py::arg("max_tilt_crash") = dc.max_tilt_crash,
           py::arg("max_distance") = dc.max_distance, py::arg("max_speed") = dc.max_speed,
           py::arg("position_noise") = dc.position_noise, py::arg("velocity_noise") = dc.velocity_noise,
           py::arg("attitude_noise") = dc.attitude_noise, py::arg("latency") = dc.latency,
           py::arg("seed") = dc.seed, py::arg("log_decimation") = dc.log_decimation,
           py::arg("stop_on_crash") = dc.stop_on_crash, py::arg("controller_start") = dc.controller_start,
           py::arg("attitude_gains") = AttitudeGains{})
      .def_readwrite("physics_rate", &SimulatorConfig::physics_rate, "Hz (RK4 step)")
      .def_readwrite("attitude_rate", &SimulatorConfig::attitude_rate, "Hz, divides physics_rate")
      .def_readwrite("controller_rate", &SimulatorConfig::controller_rate, "Hz, divides physics_rate")
      .def_readwrite("motor_time_constant", &SimulatorConfig::motor_time_constant, "s, 0 = no lag")
      .def_readwrite("floor_altitude", &SimulatorConfig::floor_altitude, "m; crash when -p3 < it")
      .def_readwrite("max_tilt_crash", &SimulatorConfig::max_tilt_crash, "rad; crash beyond this tilt")
      .def_readwrite("max_distance", &SimulatorConfig::max_distance, "m; crash (out_of_bounds) when |p| is beyond it")
      .def_readwrite("max_speed", &SimulatorConfig::max_speed, "m/s; crash (out_of_bounds) when |v| is beyond it")
      .def_readwrite("position_noise", &SimulatorConfig::position_noise, "m, std")
      .def_readwrite("velocity_noise", &SimulatorConfig::velocity_noise, "m/s, std")
      .def_readwrite("attitude_noise", &SimulatorConfig::attitude_noise, "rad, std of the mocap yaw")
      .def_readwrite("latency", &SimulatorConfig::latency, "s, mocap delay, a multiple of the physics step")
      .def_readwrite("seed", &SimulatorConfig::seed, "measurement noise seed")
      .def_readwrite("log_decimation", &SimulatorConfig::log_decimation, "log every N physics steps")
      .def_readwrite("stop_on_crash", &SimulatorConfig::stop_on_crash)
      .def_readwrite("rotor_drag", &SimulatorConfig::rotor_drag,
                     "rotor drag -R D R^T (v - v_air) on the vehicle (VehicleParams.rotor_drag); "
                     "the winds act through it")
      .def_readwrite("controller_start", &SimulatorConfig::controller_start,
                     "s; hover at p_d(0) before, the maneuver controller (restarted) from it on")
      .def_readwrite("attitude_gains", &SimulatorConfig::attitude_gains)
      .def("validate", &SimulatorConfig::validate, "Raise ValueError naming a bad field.")
      .def("__repr__", [](const SimulatorConfig& c) {
        std::ostringstream s;
        s << "SimulatorConfig(physics_rate=" << c.physics_rate << ", attitude_rate=" << c.attitude_rate
          << ", controller_rate=" << c.controller_rate << ", motor_time_constant=" << c.motor_time_constant
          << ", floor_altitude=" << c.floor_altitude << ", max_tilt_crash=" << c.max_tilt_crash
          << ", max_distance=" << c.max_distance << ", max_speed=" << c.max_speed
          << ", position_noise=" << c.position_noise << ", velocity_noise=" << c.velocity_noise
          << ", attitude_noise=" << c.attitude_noise << ", latency=" << c.latency << ", seed=" << c.seed
          << ", log_decimation=" << c.log_decimation << ", stop_on_crash=" << (c.stop_on_crash ? "True" : "False")
          << ", controller_start=" << c.controller_start << ")";
        return s.str();
      });

  // ---- disturbances --------------------------------------------------------------------
  const Hold dh{};
  py::class_<Hold>(m, "Hold",
                   "A stiff hand: spring-damper toward `point` (None: the position when the hold "
                   "starts), velocity and body-rate damping, force magnitude limited; active for "
                   "start <= t < end, then released.")
      .def(py::init([](double start, double end, const std::optional<Vec3>& point, double stiffness, double damping,
                       double angular_damping, double force_limit) {
             return validated(Hold{start, end, point, stiffness, damping, angular_damping, force_limit});
           }),
           py::kw_only(), py::arg("start") = dh.start, py::arg("end") = dh.end, py::arg("point") = py::none(),
           py::arg("stiffness") = dh.stiffness, py::arg("damping") = dh.damping,
           py::arg("angular_damping") = dh.angular_damping, py::arg("force_limit") = dh.force_limit)
      .def_readwrite("start", &Hold::start, "s")
      .def_readwrite("end", &Hold::end, "s (inf: never released)")
      .def_readwrite("point", &Hold::point, "NED m, or None")
      .def_readwrite("stiffness", &Hold::stiffness, "N/m")
      .def_readwrite("damping", &Hold::damping, "N s/m")
      .def_readwrite("angular_damping", &Hold::angular_damping, "N m s")
      .def_readwrite("force_limit", &Hold::force_limit, "N")
      .def("validate", &Hold::validate)
      .def("__repr__", [](const Hold& h) {
        std::ostringstream s;
        s << "Hold(start=" << h.start << ", end=" << h.end << ", point=" << opt_str(h.point)
          << ", stiffness=" << h.stiffness << ", damping=" << h.damping
          << ", angular_damping=" << h.angular_damping << ", force_limit=" << h.force_limit << ")";
        return s.str();
      });

  const Payload dp{};
  py::class_<Payload>(m, "Payload",
                      "A box on the floor (Coulomb friction, static = kinetic) dragged through a "
                      "thread tied to the vehicle: slack, or taut as a stiff unilateral spring-damper "
                      "(tension >= 0). box_position None: on the floor right below the vehicle at reset.")
      .def(py::init([](double mass, double friction_coefficient, double thread_length,
                       const std::optional<Vec3>& box_position, double floor_altitude, double thread_stiffness,
                       double thread_damping_ratio) {
             return validated(Payload{mass, friction_coefficient, thread_length, box_position, floor_altitude,
                                      thread_stiffness, thread_damping_ratio});
           }),
           py::kw_only(), py::arg("mass") = dp.mass, py::arg("friction_coefficient") = dp.friction_coefficient,
           py::arg("thread_length") = dp.thread_length, py::arg("box_position") = py::none(),
           py::arg("floor_altitude") = dp.floor_altitude, py::arg("thread_stiffness") = dp.thread_stiffness,
           py::arg("thread_damping_ratio") = dp.thread_damping_ratio)
      .def_readwrite("mass", &Payload::mass, "kg")
      .def_readwrite("friction_coefficient", &Payload::friction_coefficient)
      .def_readwrite("thread_length", &Payload::thread_length, "m")
      .def_readwrite("box_position", &Payload::box_position, "NED m, or None")
      .def_readwrite("floor_altitude", &Payload::floor_altitude, "m")
      .def_readwrite("thread_stiffness", &Payload::thread_stiffness, "N/m when taut")
      .def_readwrite("thread_damping_ratio", &Payload::thread_damping_ratio)
      .def("validate", &Payload::validate)
      .def("__repr__", [](const Payload& p) {
        std::ostringstream s;
        s << "Payload(mass=" << p.mass << ", friction_coefficient=" << p.friction_coefficient
          << ", thread_length=" << p.thread_length << ", box_position=" << opt_str(p.box_position)
          << ", floor_altitude=" << p.floor_altitude << ")";
        return s.str();
      });

  const Wind dw{};
  py::class_<Wind>(m, "Wind",
                   "Air velocity = mean + gusts (per axis an Ornstein-Uhlenbeck process, std "
                   "gust_intensity, correlation time length_scale / max(|mean|, 1 m/s), seeded); force "
                   "= drag_coefficient (air velocity - vehicle velocity).")
      .def(py::init([](const Vec3& mean, double gust_intensity, double length_scale, std::uint64_t seed,
                       double drag_coefficient) {
             return validated(Wind{mean, gust_intensity, length_scale, seed, drag_coefficient});
           }),
           py::kw_only(), py::arg("mean") = dw.mean, py::arg("gust_intensity") = dw.gust_intensity,
           py::arg("length_scale") = dw.length_scale, py::arg("seed") = dw.seed,
           py::arg("drag_coefficient") = dw.drag_coefficient)
      .def_readwrite("mean", &Wind::mean, "m/s NED")
      .def_readwrite("gust_intensity", &Wind::gust_intensity, "m/s, std")
      .def_readwrite("length_scale", &Wind::length_scale, "m")
      .def_readwrite("seed", &Wind::seed)
      .def_readwrite("drag_coefficient", &Wind::drag_coefficient, "N s/m")
      .def("validate", &Wind::validate)
      .def("__repr__", [](const Wind& w) {
        std::ostringstream s;
        s << "Wind(mean=" << vec_str(w.mean) << ", gust_intensity=" << w.gust_intensity
          << ", length_scale=" << w.length_scale << ", seed=" << w.seed
          << ", drag_coefficient=" << w.drag_coefficient << ")";
        return s.str();
      });

  py::class_<ModelMismatch>(m, "ModelMismatch",
                            "The true vehicle vs the controllers' model: mass scaled (same inertia), "
                            "motor thrust scaled, measured attitude biased [roll, pitch, yaw].")
      .def(py::init([](double mass_scale, double thrust_scale, const Vec3& attitude_bias) {
             return validated(ModelMismatch{mass_scale, thrust_scale, attitude_bias});
           }),
           py::kw_only(), py::arg("mass_scale") = 1.0, py::arg("thrust_scale") = 1.0,
           py::arg("attitude_bias") = Vec3::Zero())
      .def_readwrite("mass_scale", &ModelMismatch::mass_scale)
      .def_readwrite("thrust_scale", &ModelMismatch::thrust_scale)
      .def_readwrite("attitude_bias", &ModelMismatch::attitude_bias, "rad")
      .def("validate", &ModelMismatch::validate)
      .def("__repr__", [](const ModelMismatch& d) {
        std::ostringstream s;
        s << "ModelMismatch(mass_scale=" << d.mass_scale << ", thrust_scale=" << d.thrust_scale
          << ", attitude_bias=" << vec_str(d.attitude_bias) << ")";
        return s.str();
      });

  // ---- log -------------------------------------------------------------------------------
  py::class_<SimLog>(m, "SimLog",
                     "Time series of a run. Row k: the state at t[k] and what was applied over the "
                     "next physics step; a crash adds a last row at the crash.")
      .def("as_dict", &log_dict, "dict of numpy arrays (copies), n samples each.")
      .def("__getitem__", &log_column, py::arg("key"), "One column as a numpy array.")
      .def("__len__", &SimLog::size)
      .def("keys", [](const SimLog&) { return log_keys(); }, "The column names of as_dict().")
      .def_readonly("crashed", &SimLog::crashed)
      .def_readonly("crash_time", &SimLog::crash_time, "s, nan if none")
      .def_property_readonly("crash_reason", [](const SimLog& l) { return std::string(to_string(l.crash_reason)); },
                             "'', 'floor', 'tilt', 'non_finite' or 'out_of_bounds'")
      .def(
          "to_npz",
          [](const SimLog& log, const py::object& path) {
            const std::string target = fspath(path);
            // numpy.savez writes <dir>.npz beside a directory: refuse it instead.
            if (py::module_::import("os").attr("path").attr("isdir")(target).cast<bool>())
            {
              const std::string msg = "SimLog.to_npz: '" + target + "' is a directory; give a file name";
              PyErr_SetString(PyExc_IsADirectoryError, msg.c_str());
              throw py::error_already_set();
            }
            py::dict d = log_dict(log);
            d["crashed"] = py::bool_(log.crashed);
            d["crash_time"] = py::float_(log.crash_time);
            d["crash_reason"] = py::str(to_string(log.crash_reason));
            py::module_::import("numpy").attr("savez")(target, **d);
          },
          py::arg("path"), "Save the columns (and crashed, crash_time, crash_reason) with numpy.savez.")
      .def(
          "to_csv", [](const SimLog& log, const py::object& path) { log.write_csv(fspath(path)); },
          py::arg("path"),
          "Write a CSV: a header line (t, p_x, p_y, p_z, ..., see csv_columns), one row per sample.")
      .def_static("csv_columns", &SimLog::csv_columns, "The CSV header, in order.");

  // ---- simulator -------------------------------------------------------------------------
  py::class_<PySimulator>(m, "Simulator",
                        "Closed-loop Crazyflie simulation: RK4 rigid body at physics_rate, motors, the "
                        "onboard attitude loop at attitude_rate, the outer Controller at controller_rate "
                        "(zero-order hold), mocap measurements, disturbances, crash detection.\n"
                        "Not thread-safe: run() releases the GIL, and while it runs any other call on "
                        "the same Simulator (from another thread) raises RuntimeError. Use one "
                        "Simulator per thread.")
      .def(py::init([](const Trajectory& trajectory, const ControllerConfig& controller_config,
                       SimulatorConfig config, const std::vector<Disturbance>& disturbances,
                       const std::optional<VehicleParams>& vehicle, const std::optional<double>& controller_start) {
             if (controller_start) config.controller_start = *controller_start;
             return PySimulator(Simulator(trajectory, controller_config, config, disturbances, vehicle));
           }),
           py::arg("trajectory"),
           py::arg_v("controller_config", ControllerConfig{}, "ControllerConfig()"),
           py::arg_v("config", SimulatorConfig{}, "SimulatorConfig()"),
           py::arg_v("disturbances", std::vector<Disturbance>{}, "[]"),
           py::arg("vehicle") = py::none(), py::kw_only(), py::arg("controller_start") = py::none(),
           "`vehicle`: the true vehicle (None: controller_config.vehicle). `disturbances`: a list of "
           "Hold, Payload, Wind, ModelMismatch. `controller_start` overrides config.controller_start. "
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
      .def("step", [](PySimulator& s) { const InUse guard(s); return s.step(); },
           "One physics step, not logged; False once a crash stopped the run.")
      .def_property_readonly("time", [](const PySimulator& s) { s.require_idle(); return s.time(); }, "s")
      .def_property_readonly("state", [](const PySimulator& s) { s.require_idle(); return s.state(); },
                             "RigidBodyState now")
      .def_property_readonly("motor_forces", [](const PySimulator& s) { s.require_idle(); return Vec4(s.motor_forces()); },
                             "N per motor, now")
      .def_property_readonly("control_output", [](const PySimulator& s) { s.require_idle(); return s.control_output(); },
                             "the outer loop's last output")
      .def_property_readonly("crashed", [](const PySimulator& s) { s.require_idle(); return s.crashed(); })
      .def_property_readonly("crash_time", [](const PySimulator& s) { s.require_idle(); return s.crash_time(); })
      .def_property_readonly("crash_reason", [](const PySimulator& s) {
        s.require_idle();
        return std::string(to_string(s.crash_reason()));
      })
      .def_property_readonly("stopped", [](const PySimulator& s) { s.require_idle(); return s.stopped(); })
      .def_property_readonly("config", [](const PySimulator& s) { return s.config(); })
      .def_property_readonly("true_vehicle", [](const PySimulator& s) { return s.true_vehicle(); },
                             "the physics (mass scaled)")
      .def_property_readonly("controller", [](const PySimulator& s) -> const Controller& {
        s.require_idle();
        return s.controller();
      }, py::return_value_policy::reference_internal);
}
