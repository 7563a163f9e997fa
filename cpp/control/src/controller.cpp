#include "manreg/controller.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace manreg {

namespace {

const ControllerConfig& validated(const ControllerConfig& config) {
  config.validate();
  return config;
}

VehicleParams with_thrust_limit(const VehicleParams& vehicle, double max_thrust) {
  VehicleParams v = vehicle;
  if (max_thrust > 0.0) v.motor_thrust_max = max_thrust / 4.0;
  return v;
}

// The projector options with hysteresis_cost raised to the cost of a branch_hysteresis
// position error along the axis the metric weighs least.
ProjectorOptions with_branch_hysteresis(const ControllerConfig& config, const LyapunovMetric& metric) {
  ProjectorOptions options = config.projector;
  const double weight = metric.P_z.diagonal().head<3>().minCoeff();
  const double cost = config.branch_hysteresis * config.branch_hysteresis * weight;
  options.hysteresis_cost = std::max(options.hysteresis_cost, cost);
  return options;
}

}  // namespace

void ControllerConfig::validate() const {
  vehicle.validate();
  gains.validate();
  {
    // Gains that pass validate() can still be so extreme (1e300) that P overflows.
    const LyapunovMetric metric = lyapunov_metric(gains);
    if (!metric.P_full.allFinite() || !metric.P_z.allFinite() || !metric.W.allFinite() ||
        !metric.integral_shift.allFinite() ||
        Eigen::LLT<Mat7>(metric.P_z).info() != Eigen::Success) {
      std::ostringstream msg;
      msg << "ControllerConfig.gains: the Lyapunov metric P of kp = [" << gains.kp.transpose()
          << "], kd = [" << gains.kd.transpose() << "], ki = [" << gains.ki.transpose()
          << "], kpsi = " << gains.kpsi
          << " is not finite or not positive definite in floating point (gains too extreme)";
      throw std::invalid_argument(msg.str());
    }
  }
  projector.validate();
  for (int i = 0; i < 3; ++i) {
    if (!std::isfinite(integral_limit[i]) || integral_limit[i] <= 0.0) {
      std::ostringstream msg;
      msg << "ControllerConfig.integral_limit[" << i << "] = " << integral_limit[i]
          << ": must be positive and finite";
      throw std::invalid_argument(msg.str());
    }
  }
  if (!std::isfinite(max_thrust) || max_thrust < 0.0 ||
      (max_thrust > 0.0 && max_thrust <= vehicle.hover_thrust())) {
    std::ostringstream msg;
    msg << "ControllerConfig.max_thrust = " << max_thrust
        << ": must be 0 (the vehicle's limit) or above the hover thrust " << vehicle.hover_thrust()
        << " N";
    throw std::invalid_argument(msg.str());
  }
  if (!std::isfinite(branch_hysteresis) || branch_hysteresis < 0.0) {
    std::ostringstream msg;
    msg << "ControllerConfig.branch_hysteresis = " << branch_hysteresis
        << ": must be finite and >= 0";
    throw std::invalid_argument(msg.str());
  }
  if (std::isnan(max_rewind) || max_rewind < 0.0) {
    std::ostringstream msg;
    msg << "ControllerConfig.max_rewind = " << max_rewind << ": must be >= 0 (inf: no limit)";
    throw std::invalid_argument(msg.str());
  }
  if (!std::isfinite(arrival_radius) || arrival_radius < 0.0) {
    std::ostringstream msg;
    msg << "ControllerConfig.arrival_radius = " << arrival_radius << ": must be finite and >= 0";
    throw std::invalid_argument(msg.str());
  }
  if (!std::isfinite(observer_bandwidth) || observer_bandwidth <= 0.0 || observer_bandwidth > 50.0) {
    std::ostringstream msg;
    msg << "ControllerConfig.observer_bandwidth = " << observer_bandwidth << ": must be in (0, 50] rad/s";
    throw std::invalid_argument(msg.str());
  }
  if (!std::isfinite(along_path_limit) || along_path_limit < 0.0) {
    std::ostringstream msg;
    msg << "ControllerConfig.along_path_limit = " << along_path_limit << ": must be finite and >= 0";
    throw std::invalid_argument(msg.str());
  }
  for (int i = 0; i < 3; ++i) {
    if (!std::isfinite(feedforward_limit[i]) || feedforward_limit[i] <= 0.0) {
      std::ostringstream msg;
      msg << "ControllerConfig.feedforward_limit[" << i << "] = " << feedforward_limit[i]
          << ": must be positive and finite";
      throw std::invalid_argument(msg.str());
    }
  }
  if (std::isnan(integration_band) || integration_band <= 0.0) {
    std::ostringstream msg;
    msg << "ControllerConfig.integration_band = " << integration_band << ": must be > 0 (inf: no band)";
    throw std::invalid_argument(msg.str());
  }
  switch (disturbance_rejection) {
    case DisturbanceRejection::paper:
    case DisturbanceRejection::conditional_integration:
    case DisturbanceRejection::split_integrator:
    case DisturbanceRejection::observer: break;
    default: {
      std::ostringstream msg;
      msg << "ControllerConfig.disturbance_rejection = " << static_cast<int>(disturbance_rejection)
          << ": not a DisturbanceRejection";
      throw std::invalid_argument(msg.str());
    }
  }
  if (!std::isfinite(rest_speed) || rest_speed < 0.0) {
    std::ostringstream msg;
    msg << "ControllerConfig.rest_speed = " << rest_speed << ": must be finite and >= 0";
    throw std::invalid_argument(msg.str());
  }
  const auto require_nonnegative = [](const char* name, double value, bool positive) {
    if (std::isfinite(value) && (positive ? value > 0.0 : value >= 0.0)) return;
    std::ostringstream msg;
    msg << "ControllerConfig." << name << " = " << value << ": must be finite and "
        << (positive ? "> 0" : ">= 0");
    throw std::invalid_argument(msg.str());
  };
  require_nonnegative("stretch_xy_error_max", stretch_xy_error_max, false);
  require_nonnegative("stretch_z_error_max", stretch_z_error_max, false);
  require_nonnegative("leash_time", leash_time, false);
  require_nonnegative("update_gain", update_gain, false);
  require_nonnegative("update_rate_max", update_rate_max, true);
  if (static_cast<unsigned>(time_source) > static_cast<unsigned>(TimeSource::update_law)) {
    std::ostringstream msg;
    msg << "ControllerConfig.time_source = " << static_cast<unsigned>(time_source)
        << ": not a TimeSource";
    throw std::invalid_argument(msg.str());
  }
}

ReferenceTimeRules ControllerConfig::reference_time_rules() const noexcept {
  ReferenceTimeRules r;
  r.source = time_source;
  r.project_with_integral = project_with_integral;
  r.integral = gains.has_integral();
  r.rest_speed = rest_speed;
  r.max_rewind = max_rewind;
  r.arrival_radius = arrival_radius;
  r.stretch_xy_error_max = stretch_xy_error_max;
  r.stretch_z_error_max = stretch_z_error_max;
  r.leash_time = leash_time;
  r.update_gain = update_gain;
  r.update_rate_max = update_rate_max;
  return r;
}

Controller::Controller(Trajectory trajectory, const ControllerConfig& config)
    : config_(validated(config)),
      command_vehicle_(with_thrust_limit(config.vehicle, config.max_thrust)),
      command_limits_(command_vehicle_),
      metric_(lyapunov_metric(config.gains)),
      projector_(std::move(trajectory), metric_.P_z, with_branch_hysteresis(config, metric_)),
      time_(projector_.trajectory(), config_.reference_time_rules(), metric_) {}

double Controller::remaining_length(double tau) const noexcept {
  return time_.remaining_length(tau);
}

void Controller::reset(double t_start) noexcept {
  t_start_ = std::isfinite(t_start) ? t_start : 0.0;
  t_prev_ = t_start_;
  time_.reset(t_start_);
  started_ = false;
  eta_.setZero();
  estimate_.setZero();
  v_prev_.setZero();
  mu_applied_prev_.setZero();
  speed_integral_ = 0.0;
  integrate_prev_ = false;
}

bool Controller::output_finite(const ControlOutput& out) noexcept {
  return std::isfinite(out.command.thrust) && std::isfinite(out.command.roll) &&
         std::isfinite(out.command.pitch) && std::isfinite(out.command.yaw_rate) &&
         std::isfinite(out.tau) && out.z_ref.allFinite() && out.mu.allFinite() &&
         out.mu_applied.allFinite() && out.integral.allFinite() && out.feedforward.allFinite() &&
         std::isfinite(out.yaw_setpoint) && std::isfinite(out.lyapunov) &&
         std::isfinite(out.projection.tau) && std::isfinite(out.projection.cost) &&
         std::isfinite(out.projection.gradient);
}

void Controller::write_safe_hover(ControlOutput& out, Status status) const noexcept {
  out.command = AttitudeCommand{command_vehicle_.hover_thrust(), 0.0, 0.0, 0.0};
  out.tau = time_.tau();
  out.z_ref = projector_.trajectory().state(time_.tau());
  out.yaw_setpoint = out.z_ref[zi::psi];
  out.mu.setZero();
  out.mu_applied.setZero();
  out.integral = eta_;
  out.feedforward.setZero();
  out.lyapunov = 0.0;
  out.projection = ProjectionResult{};
  out.projection.tau = time_.tau();
  out.projection.status = ProjectionStatus::invalid_input;
  out.status = status;
}

void Controller::set_time_source(TimeSource source) noexcept {
  time_.set_source(source);  // a changed law re-initializes on the next step
  config_.time_source = source;
}

Status Controller::step(double t, const Vec7& z, ControlOutput& out) noexcept {
  const Gains& k = config_.gains;
  const Trajectory& trajectory = projector_.trajectory();

  // Non-finite input, or a time whose distance to the start or to the previous step
  // overflows (t = -1e308 then 1e308): the safe hover, nothing of the state changed.
  const bool time_ok = std::isfinite(t) && std::isfinite(t - t_start_) &&
                       (!started_ || std::isfinite(t - t_prev_));
  if (!time_ok || !z.allFinite()) {
    write_safe_hover(out, Status::invalid_input);
    return out.status;
  }
  // The final guard restores these: a refused step leaves the state of the last good one.
  const Vec3 eta_before = eta_, estimate_before = estimate_, v_prev_before = v_prev_,
             mu_applied_prev_before = mu_applied_prev_;
  const double speed_integral_before = speed_integral_;
  const bool integrate_prev_before = integrate_prev_;
  const ReferenceTime::Progress progress_before = time_.progress();

  // The observer takes the integrator's place: eta stays 0, so pi projects z itself and the
  // law is the PD part with the feedforward (P_z is a Lyapunov matrix of that PD loop too,
  // docs/disturbance-rejection.md).
  const bool integral =
      k.has_integral() && config_.disturbance_rejection != DisturbanceRejection::observer;
  Status status = Status::ok;

  // The reference time: the only line where tracking and maneuver regulation differ.
  FlatOutput ref;
  const double tau = time_.next(projector_, t, z, eta_, ref, out.projection, status);

  const Vec3 e_p = z.segment<3>(zi::p) - ref.p;
  const Vec3 e_v = z.segment<3>(zi::v) - ref.v;
  const double e_psi = wrap_angle(z[zi::psi] - ref.yaw);

  // Disturbance rejection (docs/disturbance-rejection.md): a feedforward f, mu_p -= f, whose
  // part along the path direction t (z_d'(tau)) stays within along_path_limit.
  const DisturbanceRejection rejection = config_.disturbance_rejection;
  const double dt_since = started_ ? t - t_prev_ : 0.0;
  const double speed_ref = ref.v.norm();
  const Vec3 tangent = speed_ref > 1e-9 ? Vec3(ref.v / speed_ref) : Vec3::Zero();
  const auto bound_along_path = [&](Vec3& f) noexcept {
    const double along = tangent.dot(f);
    const double lim = config_.along_path_limit;
    if (along > lim || along < -lim) {
      f.noalias() += ((along > lim ? lim : -lim) - along) * tangent;
      status |= Status::integrator_saturated;
    }
  };
  Vec3 feedforward = Vec3::Zero();
  if (rejection == DisturbanceRejection::observer) {
    // d_hat' = L (v' - mu_applied - d_hat), one Euler step over the interval just flown.
    if (started_ && dt_since > 0.0 && integrate_prev_) {
      const double L = config_.observer_bandwidth;
      const Vec3 v = z.segment<3>(zi::v);
      estimate_.noalias() += L * ((v - v_prev_) - dt_since * (mu_applied_prev_ + estimate_));
    }
    // Anti-windup: the per-axis box, the along-path bound, and if moving along the path left
    // the box (a tangent with components of both signs), a uniform scale back into it (which
    // keeps the along-path bound).
    for (int i = 0; i < 3; ++i) {
      const double lim = config_.feedforward_limit[i];
      if (estimate_[i] > lim || estimate_[i] < -lim) {
        estimate_[i] = estimate_[i] > lim ? lim : -lim;
        status |= Status::integrator_saturated;
      }
    }
    bound_along_path(estimate_);
    double scale = 1.0;
    for (int i = 0; i < 3; ++i) {
      const double size = std::abs(estimate_[i]);
      if (size > config_.feedforward_limit[i]) scale = std::min(scale, config_.feedforward_limit[i] / size);
    }
    if (scale < 1.0) {
      estimate_ *= scale;
      status |= Status::integrator_saturated;
    }
    feedforward = estimate_;
  } else if (rejection == DisturbanceRejection::split_integrator) {
    // Along the path the projection removes the position error; the speed error's integral
    // takes its place with tracking's position gain (a PI speed loop), bounded.
    const double gain = k.kp.head<2>().minCoeff();
    if (started_ && dt_since > 0.0 && integrate_prev_) speed_integral_ += dt_since * tangent.dot(e_v);
    const double lim = config_.along_path_limit / gain;
    if (speed_integral_ > lim || speed_integral_ < -lim) {
      speed_integral_ = speed_integral_ > lim ? lim : -lim;
      status |= Status::integrator_saturated;
    }
    feedforward = gain * speed_integral_ * tangent;
  }

  out.mu.head<3>() = ref.a - k.kp.cwiseProduct(e_p) - k.kd.cwiseProduct(e_v) - feedforward;
  if (integral) out.mu.head<3>() -= k.ki.cwiseProduct(eta_);
  out.mu[3] = ref.yaw_rate - k.kpsi * e_psi;
  const Status command_status =
      feedback_linearize(command_limits_, z[zi::psi], out.mu, out.command, &out.mu_applied);
  status |= command_status;
  // Conditional integration: near the path and with the command achieved.
  const bool saturated = has(command_status, Status::thrust_saturated_high | Status::thrust_saturated_low |
                                                 Status::tilt_saturated);
  const bool integrate_now = rejection == DisturbanceRejection::paper ||
                             (!saturated && e_p.norm() <= config_.integration_band);
  v_prev_ = z.segment<3>(zi::v);
  mu_applied_prev_ = out.mu_applied.head<3>();
  integrate_prev_ = integrate_now;

  // Lyapunov function of the error dynamics, with the integrator state when present.
  Vec7 e;
  e << e_p, e_v, e_psi;
  out.lyapunov = e.dot(metric_.P_z * e);
  if (integral) {
    out.lyapunov += eta_.dot(metric_.P_eta * eta_) + 2.0 * eta_.dot(metric_.P_eta_z * e);
  }

  // Integrator (forward Euler over the time since the last step), clamped.
  if (integral && started_ && integrate_now) {
    const double dt = t - t_prev_;
    if (dt > 0.0) {
      eta_ += dt * e_p;
      for (int i = 0; i < 3; ++i) {
        const double lim = config_.integral_limit[i];
        if (eta_[i] > lim || eta_[i] < -lim) {
          eta_[i] = eta_[i] > lim ? lim : -lim;
          status |= Status::integrator_saturated;
        }
      }
    }
  }

  out.tau = tau;
  out.z_ref << ref.p, ref.v, ref.yaw;
  out.yaw_setpoint = ref.yaw;
  out.integral = eta_;
  out.feedforward = feedforward;
  out.status = status;
  // Last line: no non-finite value leaves with a success status (a cost or a command that
  // overflowed for z near 1e154, extreme gains). The state stays that of the last good step.
  if (!output_finite(out)) {
    eta_ = eta_before;
    estimate_ = estimate_before;
    v_prev_ = v_prev_before;
    mu_applied_prev_ = mu_applied_prev_before;
    speed_integral_ = speed_integral_before;
    integrate_prev_ = integrate_prev_before;
    time_.restore(progress_before);
    write_safe_hover(out, Status::non_finite_output | (status & Status::invalid_input));
    return out.status;
  }
  t_prev_ = t;
  started_ = true;
  return status;
}

}  // namespace manreg
