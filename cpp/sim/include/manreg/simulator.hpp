// Closed-loop simulation of a Crazyflie-like quadrotor: the full rigid body (p, v, R, omega)
// under RK4 at a fixed physics rate, four motors (mixer, limits, optional first-order lag),
// the onboard attitude loop, the outer controller (tracking or maneuver regulation) with a
// zero-order hold between its updates, motion-capture-like measurements, and disturbances.
//
// One physics step k (t_k = k dt), in this order:
//   1. measure      true state -> mocap z (delayed by `latency`, plus noise) for the outer loop;
//                   onboard attitude = true attitude + ModelMismatch bias, gyro = true omega
//   2. outer loop   every physics_rate / controller_rate steps: the command u (held between)
//   3. attitude     every physics_rate / attitude_rate steps: torque, then the mixer -> motor
//                   targets (held between)
//   4. motors       targets clipped to the true motor limits; with a lag the force relaxes
//                   toward them (exactly, inside the RK4 stages); times ModelMismatch thrust_scale
//   5. RK4          vehicle and payload boxes together, disturbance forces at every stage
//   6. crash check  a non-finite state, |p| or |v| beyond max_distance / max_speed, altitude
//                   below floor_altitude, or tilt beyond max_tilt_crash
//   7. log          row k holds the state at t_k and what was applied over [t_k, t_k+1); a crash
//                   adds one last row with the state where it was detected. A step whose
//                   attitude loop got a non-finite command (and flew the level hover) logs
//                   Status::non_finite_output in its status.
#pragma once

#include <array>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "manreg/attitude_controller.hpp"
#include "manreg/controller.hpp"
#include "manreg/disturbance.hpp"
#include "manreg/mixer.hpp"
#include "manreg/model.hpp"
#include "manreg/trajectory.hpp"
#include "manreg/types.hpp"
#include "manreg/vehicle.hpp"

namespace manreg {

struct SimulatorConfig {
  double physics_rate = 1000.0;       // Hz; a multiple of attitude_rate and of controller_rate
  double attitude_rate = 500.0;       // Hz, onboard attitude/rate loop
  double controller_rate = 100.0;     // Hz, outer loop
  double motor_time_constant = 0.0;   // s, first-order motor lag; 0 = none
  double floor_altitude = 0.0;        // m; crash when the altitude -p3 is below it
  double max_tilt_crash = 0.5 * kPi;  // rad; crash when the body z axis tilts beyond it
  double max_distance = 1e4;          // m; crash (out_of_bounds) when |p| is beyond it
  double max_speed = 1e3;             // m/s; crash (out_of_bounds) when |v| is beyond it
  double position_noise = 0.0;        // m, std of the mocap position
  double velocity_noise = 0.0;        // m/s, std of the mocap velocity
  double attitude_noise = 0.0;        // rad, std of the mocap yaw used by the outer loop
  double latency = 0.0;               // s, mocap delay; a multiple of the physics step
  std::uint64_t seed = 0;             // measurement noise
  int log_decimation = 1;             // log every N physics steps
  bool stop_on_crash = true;
  // Rotor drag on the true vehicle: F = -R D R^T (v - v_air), D = diag(vehicle.rotor_drag) times
  // the summed rotor speeds sum_i sqrt(f_i / thrust_coefficient) (the motor forces at the start
  // of the physics step), v_air the sum of the winds' air velocities. Not in the log's
  // disturbance_force. false: no rotor drag (the paper's model).
  bool rotor_drag = true;
  // Before this time the outer loop is a second Controller, of the same configuration, on
  // Trajectory::hover at p_d(0) (level, yaw psi_d(0)) by the clock, its tau logged as 0;
  // from it on, the maneuver controller, restarted at controller_start.
  double controller_start = 0.0;  // s
  AttitudeGains attitude_gains{};

  // Throws std::invalid_argument naming the field.
  void validate() const;
  int physics_per_attitude() const noexcept;
  int physics_per_controller() const noexcept;
  int latency_steps() const noexcept;
};

// non_finite: a state component (p, v, attitude, omega) is not finite; out_of_bounds: |p| or
// |v| beyond max_distance or max_speed. Both are checked before the floor and the tilt.
enum class CrashReason : std::uint8_t { none, floor, tilt, non_finite, out_of_bounds };
// "", "floor", "tilt", "non_finite", "out_of_bounds"
const char* to_string(CrashReason reason) noexcept;

// The rigid body alone, integrated with RK4 on a unit quaternion (body to NED) and
// renormalized after each step. Why a quaternion rather than R: 4 numbers instead of 9, its
// RK4 drift is only in the norm, and normalizing is the exact projection back to SO(3)
// (no Gram-Schmidt bias between axes); R is formed when needed.
// Dynamics: p' = v, v' = g e3 - (f / m) R e3 + F / m, q' = q (0, omega) / 2,
// omega' = I^-1 (tau - omega x I omega).
class RigidBody {
 public:
  struct State {
    Vec3 p = Vec3::Zero();
    Vec3 v = Vec3::Zero();
    Vec4 q{1.0, 0.0, 0.0, 0.0};  // [w, x, y, z]
    Vec3 omega = Vec3::Zero();
  };

  // Uses vehicle.mass, inertia, gravity. Throws std::invalid_argument for a bad vehicle.
  explicit RigidBody(const VehicleParams& vehicle);

  // Throws std::invalid_argument for a non-finite state or an R that is not a rotation.
  void set_state(const RigidBodyState& x);
  RigidBodyState state() const noexcept;
  const State& raw_state() const noexcept { return x_; }

  // One RK4 step of dt with constant thrust (N, along -body z), body torque (N m) and
  // inertial force (N). Allocation-free.
  void step(double dt, double thrust, const Vec3& torque,
            const Vec3& external_force = Vec3::Zero()) noexcept;

  Vec3 angular_momentum() const noexcept;     // R I omega, inertial frame
  double rotational_energy() const noexcept;  // omega^T I omega / 2
  const VehicleParams& vehicle() const noexcept { return vehicle_; }

 private:
  VehicleParams vehicle_;
  State x_;
};

// Time series of a run; columns of n samples, vectors row-major (n x 3, n x 4).
struct SimLog {
  std::vector<double> t, p, v, rpy, omega;
  std::vector<double> tau, p_ref, v_ref, yaw_ref;
  std::vector<double> thrust_cmd, roll_cmd, pitch_cmd, yaw_rate_cmd;
  std::vector<double> thrust, motor_forces;
  std::vector<std::uint8_t> motor_saturated;
  std::vector<std::uint32_t> status;
  std::vector<std::uint8_t> projection_status;
  std::vector<double> lyapunov;
  std::vector<double> disturbance_force, payload_position, thread_tension;
  bool crashed = false;
  double crash_time = std::numeric_limits<double>::quiet_NaN();
  CrashReason crash_reason = CrashReason::none;

  int size() const noexcept { return static_cast<int>(t.size()); }
  // Sets every column to n samples (no allocation when the capacity is there already).
  void resize(int n);
  // One header line, then one line per sample; vectors spread over columns p_x, p_y, ...
  // Throws std::runtime_error when the file cannot be written.
  void write_csv(const std::string& path) const;
  static std::vector<std::string> csv_columns();
};

namespace sim_detail {
// The rigid body's constants as the RK4 stages use them: reciprocals, so that a stage
// multiplies instead of dividing (divisions are most of a stage's latency).
struct RateConstants {
  double gravity = 0.0, inv_mass = 0.0;
  Vec3 inertia = Vec3::Ones(), inv_inertia = Vec3::Ones();
  RateConstants() = default;
  explicit RateConstants(const VehicleParams& vehicle) noexcept
      : gravity(vehicle.gravity),
        inv_mass(1.0 / vehicle.mass),
        inertia(vehicle.inertia),
        inv_inertia(vehicle.inertia.cwiseInverse()) {}
};

// One RK4 step of the body under the force push - drag v and the stages' wrenches [f, tau]
// (at t, t + h/2, t + h), as the simulator takes it without payloads, holds or rotor drag:
// the portable scalar build, and the AVX one where this CPU runs it (false: none, body
// unchanged). The two give the same numbers, bit for bit (the tests compare them).
void free_rk4_scalar(const RateConstants& c, double h, const Vec3& push, double drag,
                     const Vec4 (&wrench)[3], RigidBody::State& body) noexcept;
bool free_rk4_avx(const RateConstants& c, double h, const Vec3& push, double drag,
                  const Vec4 (&wrench)[3], RigidBody::State& body) noexcept;
}  // namespace sim_detail

// An outer loop in place of the simulator's maneuver Controller (another build of the control
// library, such as the float one, behind a double interface): reset at controller_start, then
// stepped every control period from it on; the hover phase before it stays the simulator's.
// Like Controller::step, step must be allocation-free and fill every field the log reads
// (command, tau, z_ref, lyapunov, projection.status, status).
class OuterController {
 public:
  virtual ~OuterController() = default;
  virtual void reset(double t) noexcept = 0;
  virtual Status step(double t, const Vec7& z, ControlOutput& out) noexcept = 0;
};

class Simulator {
 public:
  // The outer controller is built from (trajectory, controller_config); its vehicle is what
  // the onboard software believes (attitude loop inertia, mixer). `true_vehicle` (default: the
  // same) is the physics, further changed by any ModelMismatch. Throws std::invalid_argument
  // for any bad configuration or disturbance, naming it. Resets to the default initial state.
  Simulator(Trajectory trajectory, const ControllerConfig& controller_config,
            const SimulatorConfig& config = {}, const std::vector<Disturbance>& disturbances = {},
            const std::optional<VehicleParams>& true_vehicle = std::nullopt);
  // The same with the outer controller given: many flights of one maneuver copy one
  // controller, and the copies share its ManeuverModel (no table built or copied) and one
  // hover model.
  explicit Simulator(Controller controller, const SimulatorConfig& config = {},
                     const std::vector<Disturbance>& disturbances = {},
                     const std::optional<VehicleParams>& true_vehicle = std::nullopt);

  // Back to t = 0 from `initial` (default: at rest, level, at p_d(0) with yaw psi_d(0)), motors
  // at the true trim thrust, every loop and disturbance restarted, noise reseeded.
  // Throws std::invalid_argument for a bad state or one a payload thread cannot start from.
  void reset();
  void reset(const RigidBodyState& initial);

  // Advances one physics step without logging. Returns false (and does nothing) once a crash
  // has stopped the run. Allocation-free.
  bool step() noexcept;
  // Advances round(duration * physics_rate) steps (or until a crash stops it) and logs into
  // `log`, which is resized to the samples written; it does not allocate when `log` already
  // has the capacity (see log_capacity).
  void run(double duration, SimLog& log);
  SimLog run(double duration);
  // Samples a run of `duration` can write at most.
  int log_capacity(double duration) const;

  double time() const noexcept { return static_cast<double>(step_count_) * dt_; }
  long step_count() const noexcept { return step_count_; }
  RigidBodyState state() const noexcept;
  // The integrated state itself (unit quaternion): no R formed.
  const RigidBody::State& body_state() const noexcept { return body_; }
  const Vec4& motor_forces() const noexcept { return motor_force_; }  // N, after thrust_scale
  bool motor_saturated() const noexcept { return motor_saturated_; }  // a motor at its limit
  const ControlOutput& control_output() const noexcept { return control_; }
  const AttitudeCommand& command() const noexcept { return control_.command; }
  bool crashed() const noexcept { return crash_reason_ != CrashReason::none; }
  CrashReason crash_reason() const noexcept { return crash_reason_; }
  double crash_time() const noexcept { return crash_time_; }
  bool stopped() const noexcept { return stopped_; }
  // The outer loop after controller_start: `outer` (not owned; it must outlive its use, and a
  // copy of the simulator shares it), or nullptr for controller(). Set it before a run, or
  // reset() after: it is reset at the switch to the maneuver, not when set.
  void set_outer_controller(OuterController* outer) noexcept { outer_ = outer; }
  OuterController* outer_controller() const noexcept { return outer_; }
  const BoxState& box_state(int payload) const noexcept { return boxes_[payload]; }

  const SimulatorConfig& config() const noexcept { return config_; }
  const Controller& controller() const noexcept { return controller_; }
  const VehicleParams& true_vehicle() const noexcept { return true_vehicle_; }  // mass scaled
  const DisturbanceSet& disturbances() const noexcept { return disturbances_; }

 private:
  void reset_maneuver_controller() noexcept;
  bool advance(SimLog* log) noexcept;
  void measure_and_control(bool log_now) noexcept;
  void write_sample(SimLog& log, const Vec3& rpy) noexcept;
  // Whether any disturbance acts this step (after begin_step); when none does, RK4 skips them.
  bool disturbed() const noexcept;
  void integrate(bool with_disturbances) noexcept;
  // Rotor drag at one RK4 stage (packed state y); adds to force.
  void add_rotor_drag(const Eigen::Matrix<double, 14, 1>& y, Vec3& force) const noexcept;

  SimulatorConfig config_;
  Controller controller_;
  Controller hover_;                  // before controller_start: the same law holding p_d(0)
  OuterController* outer_ = nullptr;  // after controller_start in place of controller_
  VehicleParams nominal_;             // the onboard software's vehicle
  VehicleParams true_vehicle_;        // the physics (mass scaled)
  AttitudeController attitude_;
  Mixer onboard_mixer_;
  Mixer true_mixer_;
  DisturbanceSet disturbances_;

  double dt_ = 1e-3;
  int attitude_every_ = 2;
  int controller_every_ = 10;
  int log_every_ = 1;
  double motor_decay_half_ = 0.0;  // exp(-dt / (2 T)), 0 without lag
  double motor_decay_full_ = 0.0;
  double cos_max_tilt_ = 0.0;                      // cos(config_.max_tilt_crash)
  Vec4 bias_trig_ = Vec4(0.0, 1.0, 0.0, 1.0);      // sin, cos of the roll bias, of the pitch bias
  sim_detail::RateConstants rate_;                 // of true_vehicle_
  double max_distance2_ = 0.0, max_speed2_ = 0.0;  // squared limits, just inside
  bool has_disturbance_state_ = false;  // any hold, payload or wind (begin_step / end_step)
  bool has_step_state_ = false;         // any hold or payload (begin_step)
  bool has_attitude_bias_ = false;      // a roll or pitch bias (bias_trig_ not 0, 1, 0, 1)
  // RK4 weights of dt_: h/2, h, h/6 per packed coordinate (see simulator.cpp).
  Eigen::Matrix<double, 14, 1> rk_half_ = Eigen::Matrix<double, 14, 1>::Zero();
  Eigen::Matrix<double, 14, 1> rk_full_ = Eigen::Matrix<double, 14, 1>::Zero();
  Eigen::Matrix<double, 14, 1> rk_sixth_ = Eigen::Matrix<double, 14, 1>::Zero();

  // Run-time state.
  RigidBody::State body_;
  DisturbanceSet::Boxes boxes_{};
  Vec4 motor_state_ = Vec4::Zero();    // N per motor, before thrust_scale
  Vec4 motor_target_ = Vec4::Zero();   // N per motor, clipped to the true limits
  Vec4 motor_force_ = Vec4::Zero();    // N per motor, applied now (after thrust_scale)
  Vec4 target_wrench_ = Vec4::Zero();  // true wrench of thrust_scale motor_target_
  bool motor_saturated_ = false;
  Vec3 rotor_drag_ = Vec3::Zero();    // N s/m, body diagonal of D over this physics step
  Vec3 air_velocity_ = Vec3::Zero();  // m/s NED, summed winds over this physics step
  ControlOutput control_{};
  AttitudeOutput attitude_out_{};
  MixerOutput mixer_out_{};
  bool maneuver_started_ = false;
  std::vector<Vec7> delay_line_;  // mocap z of the last latency_steps + 1 steps
  NormalRng noise_;
  std::array<DisturbanceSet::Boxes, 5> box_stages_{};  // RK4 workspace: k1..k4, the stage point
  Vec3 rpy_ = Vec3::Zero();  // true attitude at this step, the angles measure_and_control needed
  long step_count_ = 0;
  // step_count_ modulo attitude_every_, controller_every_, log_every_, the delay line's size.
  int attitude_phase_ = 0;
  int controller_phase_ = 0;
  int log_phase_ = 0;
  std::size_t delay_slot_ = 0;
  std::size_t log_cursor_ = 0;  // next row of the log being written
  CrashReason crash_reason_ = CrashReason::none;
  double crash_time_ = std::numeric_limits<double>::quiet_NaN();
  bool stopped_ = false;
};

}  // namespace manreg
