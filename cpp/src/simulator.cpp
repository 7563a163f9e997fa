#include "manreg/simulator.hpp"
#include "require.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iomanip>
#include <sstream>
#include <stdexcept>

#include <Eigen/Geometry>

namespace manreg {

namespace {

using detail::require;

// True when x is an integer multiple of nothing but rounding: |x - round(x)| <= tol max(1, |x|).
bool near_integer(double x, double tol) { return std::abs(x - std::round(x)) <= tol * std::max(1.0, std::abs(x)); }

using BodyState = RigidBody::State;

// q (0, w) / 2 with q = [w, x, y, z].
Vec4 quaternion_rate(const Vec4& q, const Vec3& w) noexcept {
  return 0.5 * Vec4(-q[1] * w[0] - q[2] * w[1] - q[3] * w[2],  //
                    q[0] * w[0] + q[2] * w[2] - q[3] * w[1],   //
                    q[0] * w[1] + q[3] * w[0] - q[1] * w[2],   //
                    q[0] * w[2] + q[1] * w[1] - q[2] * w[0]);
}

// R e3 of q / |q| (the stages of RK4 carry slightly non-unit quaternions).
Vec3 body_z_of(const Vec4& q) noexcept {
  const double w = q[0], x = q[1], y = q[2], z = q[3];
  return Vec3(2.0 * (x * z + w * y), 2.0 * (y * z - w * x), w * w - x * x - y * y + z * z) / q.squaredNorm();
}

Mat3 rotation_of(const Vec4& q) noexcept {
  return Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized().toRotationMatrix();
}

// (p, v, R, omega) of the quaternion state.
RigidBodyState full_state(const RigidBody::State& x) noexcept {
  RigidBodyState out;
  out.p = x.p;
  out.v = x.v;
  out.R = rotation_of(x.q);
  out.omega = x.omega;
  return out;
}

void body_rate(const VehicleParams& vehicle, const BodyState& x, double thrust, const Vec3& torque,
               const Vec3& force, BodyState& out) noexcept {
  const Vec3& I = vehicle.inertia;
  out.p = x.v;
  out.v = vehicle.gravity * Vec3::UnitZ() + (force - thrust * body_z_of(x.q)) / vehicle.mass;
  out.q = quaternion_rate(x.q, x.omega);
  out.omega = (torque - x.omega.cross(I.cwiseProduct(x.omega))).cwiseQuotient(I);
}

// out = x + h k
void add_scaled(const BodyState& x, double h, const BodyState& k, BodyState& out) noexcept {
  out.p = x.p + h * k.p;
  out.v = x.v + h * k.v;
  out.q = x.q + h * k.q;
  out.omega = x.omega + h * k.omega;
}

// x += h (k1 + 2 k2 + 2 k3 + k4) / 6
void rk4_combine(BodyState& x, double h, const BodyState& k1, const BodyState& k2, const BodyState& k3,
                 const BodyState& k4) noexcept {
  const double s = h / 6.0;
  x.p += s * (k1.p + 2.0 * k2.p + 2.0 * k3.p + k4.p);
  x.v += s * (k1.v + 2.0 * k2.v + 2.0 * k3.v + k4.v);
  x.q += s * (k1.q + 2.0 * k2.q + 2.0 * k3.q + k4.q);
  x.omega += s * (k1.omega + 2.0 * k2.omega + 2.0 * k3.omega + k4.omega);
  x.q.normalize();
}

Vec4 quaternion_from_rotation(const Mat3& R) {
  const Eigen::Quaterniond q(R);
  Vec4 out(q.w(), q.x(), q.y(), q.z());
  out.normalize();
  if (out[0] < 0.0) out = -out;
  return out;
}

void check_state(const RigidBodyState& x) {
  auto finite3 = [](const Vec3& a, const char* name) {
    for (int i = 0; i < 3; ++i) require(std::isfinite(a[i]), std::string("initial_state.") + name, a[i], "must be finite");
  };
  finite3(x.p, "p");
  finite3(x.v, "v");
  finite3(x.omega, "omega");
  require(x.R.allFinite(), "initial_state.R", x.R.sum(), "must be finite");
  const double orthogonality = (x.R.transpose() * x.R - Mat3::Identity()).cwiseAbs().maxCoeff();
  require(orthogonality <= 1e-6, "initial_state.R (max |R^T R - I|)", orthogonality, "not a rotation matrix");
  require(x.R.determinant() > 0.0, "initial_state.R (det)", x.R.determinant(), "not a rotation matrix");
}

}  // namespace

// ---------------------------------------------------------------------------------------------

const char* to_string(CrashReason reason) noexcept {
  switch (reason) {
    case CrashReason::none: return "";
    case CrashReason::floor: return "floor";
    case CrashReason::tilt: return "tilt";
  }
  return "";
}

void SimulatorConfig::validate() const {
  const std::string s = "SimulatorConfig.";
  require(std::isfinite(physics_rate) && physics_rate > 0.0, s + "physics_rate", physics_rate,
          "must be positive and finite");
  require(std::isfinite(attitude_rate) && attitude_rate > 0.0 && attitude_rate <= physics_rate &&
              near_integer(physics_rate / attitude_rate, 1e-9),
          s + "attitude_rate", attitude_rate, "must divide physics_rate (physics_rate / attitude_rate an integer)");
  require(std::isfinite(controller_rate) && controller_rate > 0.0 && controller_rate <= physics_rate &&
              near_integer(physics_rate / controller_rate, 1e-9),
          s + "controller_rate", controller_rate,
          "must divide physics_rate (physics_rate / controller_rate an integer)");
  require(std::isfinite(motor_time_constant) && motor_time_constant >= 0.0, s + "motor_time_constant",
          motor_time_constant, "must be finite and >= 0");
  require(std::isfinite(floor_altitude), s + "floor_altitude", floor_altitude, "must be finite");
  require(std::isfinite(max_tilt_crash) && max_tilt_crash > 0.0 && max_tilt_crash <= kPi,
          s + "max_tilt_crash", max_tilt_crash, "must be in (0, pi]");
  require(std::isfinite(position_noise) && position_noise >= 0.0, s + "position_noise", position_noise,
          "must be finite and >= 0");
  require(std::isfinite(velocity_noise) && velocity_noise >= 0.0, s + "velocity_noise", velocity_noise,
          "must be finite and >= 0");
  require(std::isfinite(attitude_noise) && attitude_noise >= 0.0, s + "attitude_noise", attitude_noise,
          "must be finite and >= 0");
  require(std::isfinite(latency) && latency >= 0.0 && latency <= 10.0 &&
              near_integer(latency * physics_rate, 1e-6),
          s + "latency", latency, "must be in [0, 10] s and a multiple of the physics step 1 / physics_rate");
  require(log_decimation >= 1, s + "log_decimation", log_decimation, "must be >= 1");
  require(std::isfinite(controller_start) && controller_start >= 0.0, s + "controller_start",
          controller_start, "must be finite and >= 0");
  try {
    attitude_gains.validate();
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(s + "attitude_gains: " + e.what());
  }
}

int SimulatorConfig::physics_per_attitude() const noexcept {
  return static_cast<int>(std::lround(physics_rate / attitude_rate));
}
int SimulatorConfig::physics_per_controller() const noexcept {
  return static_cast<int>(std::lround(physics_rate / controller_rate));
}
int SimulatorConfig::latency_steps() const noexcept {
  return static_cast<int>(std::lround(latency * physics_rate));
}

// ---------------------------------------------------------------------------------------------

RigidBody::RigidBody(const VehicleParams& vehicle) : vehicle_(vehicle) { vehicle_.validate(); }

void RigidBody::set_state(const RigidBodyState& x) {
  check_state(x);
  x_.p = x.p;
  x_.v = x.v;
  x_.q = quaternion_from_rotation(x.R);
  x_.omega = x.omega;
}

RigidBodyState RigidBody::state() const noexcept { return full_state(x_); }

void RigidBody::step(double dt, double thrust, const Vec3& torque, const Vec3& external_force) noexcept {
  BodyState k1, k2, k3, k4, tmp;
  body_rate(vehicle_, x_, thrust, torque, external_force, k1);
  add_scaled(x_, 0.5 * dt, k1, tmp);
  body_rate(vehicle_, tmp, thrust, torque, external_force, k2);
  add_scaled(x_, 0.5 * dt, k2, tmp);
  body_rate(vehicle_, tmp, thrust, torque, external_force, k3);
  add_scaled(x_, dt, k3, tmp);
  body_rate(vehicle_, tmp, thrust, torque, external_force, k4);
  rk4_combine(x_, dt, k1, k2, k3, k4);
}

Vec3 RigidBody::angular_momentum() const noexcept {
  return rotation_of(x_.q) * vehicle_.inertia.cwiseProduct(x_.omega);
}

double RigidBody::rotational_energy() const noexcept {
  return 0.5 * x_.omega.dot(vehicle_.inertia.cwiseProduct(x_.omega));
}

// ---------------------------------------------------------------------------------------------

void SimLog::resize(int n) {
  const auto u = static_cast<std::size_t>(std::max(n, 0));
  for (auto* c : {&t, &tau, &yaw_ref, &thrust_cmd, &roll_cmd, &pitch_cmd, &yaw_rate_cmd, &thrust,
                  &lyapunov, &thread_tension})
    c->resize(u);
  for (auto* c : {&p, &v, &rpy, &omega, &p_ref, &v_ref, &disturbance_force, &payload_position})
    c->resize(3 * u);
  motor_forces.resize(4 * u);
  motor_saturated.resize(u);
  status.resize(u);
  projection_status.resize(u);
}

std::vector<std::string> SimLog::csv_columns() {
  std::vector<std::string> c{"t"};
  auto vec = [&c](const char* name, const char* const* suffix, int n) {
    for (int i = 0; i < n; ++i) c.push_back(std::string(name) + "_" + suffix[i]);
  };
  const char* xyz[] = {"x", "y", "z"};
  const char* motors[] = {"1", "2", "3", "4"};
  vec("p", xyz, 3);
  vec("v", xyz, 3);
  c.insert(c.end(), {"roll", "pitch", "yaw"});
  vec("omega", xyz, 3);
  c.push_back("tau");
  vec("p_ref", xyz, 3);
  vec("v_ref", xyz, 3);
  c.insert(c.end(), {"yaw_ref", "thrust_cmd", "roll_cmd", "pitch_cmd", "yaw_rate_cmd", "thrust"});
  vec("motor_force", motors, 4);
  c.insert(c.end(), {"motor_saturated", "status", "projection_status", "lyapunov"});
  vec("disturbance_force", xyz, 3);
  vec("payload_position", xyz, 3);
  c.push_back("thread_tension");
  return c;
}

void SimLog::write_csv(const std::string& path) const {
  std::ofstream f(path);
  if (!f) throw std::runtime_error("SimLog.write_csv: cannot open " + path);
  const auto columns = csv_columns();
  for (std::size_t i = 0; i < columns.size(); ++i) f << (i ? "," : "") << columns[i];
  f << '\n';
  char buf[32];
  auto num = [&](double x) {
    std::snprintf(buf, sizeof buf, "%.17g", x);
    f << ',' << buf;
  };
  for (std::size_t k = 0; k < t.size(); ++k) {
    std::snprintf(buf, sizeof buf, "%.17g", t[k]);
    f << buf;
    for (const auto* c : {&p, &v, &rpy, &omega})
      for (int i = 0; i < 3; ++i) num((*c)[3 * k + i]);
    num(tau[k]);
    for (const auto* c : {&p_ref, &v_ref})
      for (int i = 0; i < 3; ++i) num((*c)[3 * k + i]);
    for (const auto* c : {&yaw_ref, &thrust_cmd, &roll_cmd, &pitch_cmd, &yaw_rate_cmd, &thrust}) num((*c)[k]);
    for (int i = 0; i < 4; ++i) num(motor_forces[4 * k + i]);
    f << ',' << static_cast<unsigned>(motor_saturated[k]) << ',' << status[k] << ','
      << static_cast<unsigned>(projection_status[k]);
    num(lyapunov[k]);
    for (const auto* c : {&disturbance_force, &payload_position})
      for (int i = 0; i < 3; ++i) num((*c)[3 * k + i]);
    num(thread_tension[k]);
    f << '\n';
  }
  if (!f) throw std::runtime_error("SimLog.write_csv: failed writing " + path);
}

// ---------------------------------------------------------------------------------------------

namespace {
const SimulatorConfig& validated(const SimulatorConfig& c) {
  c.validate();
  return c;
}
VehicleParams validated(const VehicleParams& v) {
  v.validate();
  return v;
}
}  // namespace

Simulator::Simulator(Trajectory trajectory, const ControllerConfig& controller_config,
                     const SimulatorConfig& config, const std::vector<Disturbance>& disturbances,
                     const std::optional<VehicleParams>& true_vehicle)
    : config_(validated(config)),
      controller_(std::move(trajectory), controller_config),
      nominal_(controller_config.vehicle),
      true_vehicle_(validated(true_vehicle.value_or(controller_config.vehicle))),
      attitude_(nominal_, config_.attitude_gains, config_.attitude_rate),
      onboard_mixer_(nominal_),
      true_mixer_(true_vehicle_),
      disturbances_(disturbances, true_vehicle_, 1.0 / config_.physics_rate) {
  dt_ = 1.0 / config_.physics_rate;
  attitude_every_ = config_.physics_per_attitude();
  controller_every_ = config_.physics_per_controller();
  log_every_ = config_.log_decimation;
  if (config_.motor_time_constant > 0.0) {
    motor_decay_half_ = std::exp(-0.5 * dt_ / config_.motor_time_constant);
    motor_decay_full_ = std::exp(-dt_ / config_.motor_time_constant);
  }
  true_vehicle_.mass *= disturbances_.mass_scale();
  delay_line_.assign(static_cast<std::size_t>(config_.latency_steps() + 1), Vec7::Zero());
  const Vec7 z0 = controller_.trajectory().state(0.0);
  hover_reference_ << z0.segment<3>(zi::p), Vec3::Zero(), z0[zi::psi];
  reset();
}

void Simulator::reset() {
  RigidBodyState x;
  x.p = hover_reference_.segment<3>(zi::p);
  x.R = rotation_from_rpy(0.0, 0.0, hover_reference_[zi::psi]);
  reset(x);
}

void Simulator::reset(const RigidBodyState& initial) {
  check_state(initial);
  disturbances_.reset(initial.p, boxes_);  // may throw; changes nothing then
  body_.p = initial.p;
  body_.v = initial.v;
  body_.q = quaternion_from_rotation(initial.R);
  body_.omega = initial.omega;

  const double trim = true_vehicle_.hover_thrust() / (4.0 * disturbances_.thrust_scale());
  motor_state_.setConstant(std::clamp(trim, true_vehicle_.motor_thrust_min, true_vehicle_.motor_thrust_max));
  motor_target_ = motor_state_;
  motor_force_ = disturbances_.thrust_scale() * motor_state_;
  motor_saturated_ = false;

  attitude_.reset();
  controller_.reset(config_.controller_start);
  maneuver_started_ = false;
  hover_integral_.setZero();
  control_ = ControlOutput{};
  control_.command = AttitudeCommand{nominal_.hover_thrust(), 0.0, 0.0, 0.0};
  attitude_out_ = AttitudeOutput{};
  mixer_out_ = MixerOutput{};

  const Vec3 rpy = rpy_from_rotation(initial.R);
  Vec7 z;
  z << body_.p, body_.v, wrap_angle(rpy[2] + disturbances_.attitude_bias()[2]);
  std::fill(delay_line_.begin(), delay_line_.end(), z);
  noise_.reseed(config_.seed);
  step_count_ = 0;
  crash_reason_ = CrashReason::none;
  crash_time_ = std::numeric_limits<double>::quiet_NaN();
  stopped_ = false;
}

RigidBodyState Simulator::state() const noexcept { return full_state(body_); }

void Simulator::hover_step(const Vec7& z, ControlOutput& out) noexcept {
  const Gains& k = controller_.config().gains;
  const LyapunovMetric& metric = controller_.metric();
  Vec7 e = z - hover_reference_;
  e[zi::psi] = wrap_angle(e[zi::psi]);
  const Vec3 e_p = e.segment<3>(zi::p);
  const bool integral = k.has_integral();
  out.mu.head<3>() = -k.kp.cwiseProduct(e_p) - k.kd.cwiseProduct(e.segment<3>(zi::v));
  if (integral) out.mu.head<3>() -= k.ki.cwiseProduct(hover_integral_);
  out.mu[3] = -k.kpsi * e[zi::psi];
  Status status = feedback_linearize(nominal_, z[zi::psi], out.mu, out.command, &out.mu_applied);
  out.lyapunov = e.dot(metric.P_z * e);
  if (integral) {
    out.lyapunov += hover_integral_.dot(metric.P_eta * hover_integral_) +
                    2.0 * hover_integral_.dot(metric.P_eta_z * e);
    hover_integral_ += (static_cast<double>(controller_every_) * dt_) * e_p;
    const Vec3& limit = controller_.config().integral_limit;
    for (int i = 0; i < 3; ++i) {
      if (std::abs(hover_integral_[i]) > limit[i]) {
        hover_integral_[i] = std::copysign(limit[i], hover_integral_[i]);
        status |= Status::integrator_saturated;
      }
    }
  }
  out.tau = 0.0;
  out.z_ref = hover_reference_;
  out.integral = hover_integral_;
  out.projection = ProjectionResult{};
  out.status = status;
}

void Simulator::measure_and_control() noexcept {
  const double t = time();
  const bool control_now = step_count_ % controller_every_ == 0;
  const bool attitude_now = step_count_ % attitude_every_ == 0;
  const Vec3& bias = disturbances_.attitude_bias();
  const std::size_t n = delay_line_.size();

  // Mocap: z enters the delay line every step (only needed then without latency); the
  // outer loop reads the one latency_steps old.
  Vec3 rpy_true = Vec3::Zero();
  if (attitude_now || control_now || n > 1) {
    rpy_true = rpy_from_rotation(rotation_of(body_.q));
    Vec7& slot = delay_line_[static_cast<std::size_t>(step_count_) % n];
    slot << body_.p, body_.v, wrap_angle(rpy_true[2] + bias[2]);
  }

  if (control_now) {
    Vec7 z = delay_line_[static_cast<std::size_t>(step_count_ + 1) % n];
    if (config_.position_noise > 0.0)
      for (int i = 0; i < 3; ++i) z[zi::p + i] += config_.position_noise * noise_.normal();
    if (config_.velocity_noise > 0.0)
      for (int i = 0; i < 3; ++i) z[zi::v + i] += config_.velocity_noise * noise_.normal();
    if (config_.attitude_noise > 0.0) z[zi::psi] = wrap_angle(z[zi::psi] + config_.attitude_noise * noise_.normal());

    // Half a physics step of slack so that controller_start = k dt switches at step k.
    if (t + 0.5 * dt_ < config_.controller_start) {
      hover_step(z, control_);
    } else {
      if (!maneuver_started_) {
        controller_.reset(config_.controller_start);
        maneuver_started_ = true;
      }
      controller_.step(t, z, control_);
    }
  }

  if (attitude_now) {
    attitude_.step(rpy_true + bias, body_.omega, control_.command, attitude_out_);
    onboard_mixer_.mix(attitude_out_.thrust, attitude_out_.torque, mixer_out_);
    motor_target_ = mixer_out_.forces.cwiseMax(true_vehicle_.motor_thrust_min)
                        .cwiseMin(true_vehicle_.motor_thrust_max);
    motor_saturated_ = mixer_out_.saturated() || motor_target_ != mixer_out_.forces;
  }
  if (motor_decay_full_ == 0.0) motor_state_ = motor_target_;
  motor_force_ = disturbances_.thrust_scale() * motor_state_;
}

void Simulator::integrate() noexcept {
  const double h = dt_;
  const double scale = disturbances_.thrust_scale();
  Vec4 motors_mid = motor_target_, motors_end = motor_target_;
  if (motor_decay_full_ != 0.0) {  // f(s) = target + (f0 - target) exp(-s / T)
    motors_mid = motor_target_ + motor_decay_half_ * (motor_state_ - motor_target_);
    motors_end = motor_target_ + motor_decay_full_ * (motor_state_ - motor_target_);
  }
  const int boxes = disturbances_.payload_count();

  auto rate = [&](const Stage& x, const Vec4& motors, Stage& k) {
    const Vec4 wrench = true_mixer_.wrench_from_forces(scale * motors);
    DisturbanceWrench d;
    disturbances_.evaluate(x.body.p, x.body.v, x.body.omega, x.boxes, d, k.boxes);
    body_rate(true_vehicle_, x.body, wrench[0], wrench.tail<3>() + d.torque, d.force, k.body);
  };
  auto add = [&](const Stage& x, double s, const Stage& k, Stage& out) {
    add_scaled(x.body, s, k.body, out.body);
    for (int i = 0; i < boxes; ++i) {
      out.boxes[i].p = x.boxes[i].p + s * k.boxes[i].p;
      out.boxes[i].v = x.boxes[i].v + s * k.boxes[i].v;
    }
  };

  Stage& x0 = stages_[0];
  Stage& k1 = stages_[1];
  Stage& k2 = stages_[2];
  Stage& k3 = stages_[3];
  Stage& k4 = stages_[4];
  Stage& tmp = stages_[5];
  x0.body = body_;
  for (int i = 0; i < boxes; ++i) x0.boxes[i] = boxes_[i];
  rate(x0, motor_state_, k1);
  add(x0, 0.5 * h, k1, tmp);
  rate(tmp, motors_mid, k2);
  add(x0, 0.5 * h, k2, tmp);
  rate(tmp, motors_mid, k3);
  add(x0, h, k3, tmp);
  rate(tmp, motors_end, k4);

  rk4_combine(body_, h, k1.body, k2.body, k3.body, k4.body);
  const double s = h / 6.0;
  for (int i = 0; i < boxes; ++i) {
    boxes_[i].p += s * (k1.boxes[i].p + 2.0 * k2.boxes[i].p + 2.0 * k3.boxes[i].p + k4.boxes[i].p);
    boxes_[i].v += s * (k1.boxes[i].v + 2.0 * k2.boxes[i].v + 2.0 * k3.boxes[i].v + k4.boxes[i].v);
  }
  motor_state_ = motors_end;
}

void Simulator::write_sample(SimLog& log, const Vec3& disturbance_force) noexcept {
  const std::size_t k = log_cursor_;
  if (k >= log.t.size()) return;
  ++log_cursor_;
  const Vec3 rpy = rpy_from_rotation(rotation_of(body_.q));
  auto put3 = [k](std::vector<double>& c, const Vec3& x) {
    for (int i = 0; i < 3; ++i) c[3 * k + i] = x[i];
  };
  log.t[k] = time();
  put3(log.p, body_.p);
  put3(log.v, body_.v);
  put3(log.rpy, rpy);
  put3(log.omega, body_.omega);
  log.tau[k] = control_.tau;
  put3(log.p_ref, control_.z_ref.segment<3>(zi::p));
  put3(log.v_ref, control_.z_ref.segment<3>(zi::v));
  log.yaw_ref[k] = control_.z_ref[zi::psi];
  log.thrust_cmd[k] = control_.command.thrust;
  log.roll_cmd[k] = control_.command.roll;
  log.pitch_cmd[k] = control_.command.pitch;
  log.yaw_rate_cmd[k] = control_.command.yaw_rate;
  log.thrust[k] = motor_force_.sum();
  for (int i = 0; i < 4; ++i) log.motor_forces[4 * k + i] = motor_force_[i];
  log.motor_saturated[k] = motor_saturated_ ? 1 : 0;
  log.status[k] = static_cast<std::uint32_t>(control_.status);
  log.projection_status[k] = static_cast<std::uint8_t>(control_.projection.status);
  log.lyapunov[k] = control_.lyapunov;
  put3(log.disturbance_force, disturbance_force);
  if (disturbances_.payload_count() > 0) {
    put3(log.payload_position, boxes_[0].p);
    log.thread_tension[k] = disturbances_.thread_tension(0, body_.p, body_.v, boxes_);
  } else {
    put3(log.payload_position, Vec3::Constant(std::numeric_limits<double>::quiet_NaN()));
    log.thread_tension[k] = 0.0;
  }
}

bool Simulator::advance(SimLog* log) noexcept {
  if (stopped_) return false;
  measure_and_control();
  disturbances_.begin_step(time(), body_.p, body_.v, boxes_);
  auto disturbance_force = [this]() {
    DisturbanceWrench d;
    DisturbanceSet::Boxes unused;
    disturbances_.evaluate(body_.p, body_.v, body_.omega, boxes_, d, unused);
    return d.force;
  };
  if (log && step_count_ % log_every_ == 0) write_sample(*log, disturbance_force());

  integrate();
  disturbances_.end_step(boxes_);
  ++step_count_;

  if (crash_reason_ == CrashReason::none) {
    const double tilt_cos = 1.0 - 2.0 * (body_.q[1] * body_.q[1] + body_.q[2] * body_.q[2]);  // R33
    if (-body_.p.z() < config_.floor_altitude) {
      crash_reason_ = CrashReason::floor;
    } else if (tilt_cos < std::cos(config_.max_tilt_crash)) {
      crash_reason_ = CrashReason::tilt;
    }
    if (crash_reason_ != CrashReason::none) {
      crash_time_ = time();
      motor_force_ = disturbances_.thrust_scale() * motor_state_;
      if (log) write_sample(*log, disturbance_force());
      if (config_.stop_on_crash) stopped_ = true;
    }
  }
  return true;
}

bool Simulator::step() noexcept { return advance(nullptr); }

int Simulator::log_capacity(double duration) const {
  require(std::isfinite(duration) && duration >= 0.0 && duration * config_.physics_rate < 2e9,
          "duration", duration, "must be finite, >= 0 and below 2e9 physics steps");
  const long steps = std::lround(duration * config_.physics_rate);
  return static_cast<int>(steps / log_every_ + 2);
}

void Simulator::run(double duration, SimLog& log) {
  const int capacity = log_capacity(duration);
  const long steps = std::lround(duration * config_.physics_rate);
  log.resize(capacity);
  log_cursor_ = 0;
  for (long i = 0; i < steps; ++i) {
    if (!advance(&log)) break;
  }
  log.resize(static_cast<int>(log_cursor_));
  log.crashed = crashed();
  log.crash_time = crash_time_;
  log.crash_reason = crash_reason_;
}

SimLog Simulator::run(double duration) {
  SimLog log;
  run(duration, log);
  return log;
}

}  // namespace manreg
