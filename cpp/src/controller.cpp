#include "manreg/controller.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace manreg {

namespace {

constexpr int kArcSamples = 1024;  // arc-length table of a finite maneuver (arrival_radius)

const ControllerConfig& validated(const ControllerConfig& config) {
  config.validate();
  return config;
}

VehicleParams with_thrust_limit(const VehicleParams& vehicle, double max_thrust) {
  VehicleParams v = vehicle;
  if (max_thrust > 0.0) v.motor_thrust_max = max_thrust / 4.0;
  return v;
}

Status status_of(ProjectionStatus s) noexcept {
  switch (s) {
    case ProjectionStatus::converged: return Status::ok;
    case ProjectionStatus::clamped_start:
    case ProjectionStatus::clamped_end: return Status::projection_clamped;
    case ProjectionStatus::degenerate: return Status::projection_degenerate;
    case ProjectionStatus::fell_back_to_global: return Status::projection_fallback;
    case ProjectionStatus::not_converged: return Status::projection_not_converged;
    case ProjectionStatus::invalid_input: return Status::invalid_input;
  }
  return Status::ok;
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
}

Controller::Controller(Trajectory trajectory, const ControllerConfig& config)
    : config_(validated(config)),
      command_vehicle_(with_thrust_limit(config.vehicle, config.max_thrust)),
      command_limits_(command_vehicle_),
      metric_(lyapunov_metric(config.gains)),
      projector_(std::move(trajectory), metric_.P_z, with_branch_hysteresis(config, metric_)) {
  const Trajectory& t = projector_.trajectory();
  if (!t.periodic()) {
    end_position_ = t.state(t.duration()).head<3>();
    arc_length_.resize(kArcSamples + 1);
    arc_length_[0] = 0.0;
    Vec3 previous = t.state(0.0).head<3>();
    for (int i = 1; i <= kArcSamples; ++i) {
      const Vec3 p = t.state(t.duration() * i / kArcSamples).head<3>();
      arc_length_[static_cast<std::size_t>(i)] = arc_length_[static_cast<std::size_t>(i - 1)] + (p - previous).norm();
      previous = p;
    }
  }
}

double Controller::remaining_length(double tau) const noexcept {
  if (arc_length_.empty() || !std::isfinite(tau)) return 0.0;
  const double T = projector_.trajectory().duration();
  const double x = std::min(std::max(tau / T, 0.0), 1.0) * kArcSamples;
  const int i = std::min(static_cast<int>(x), kArcSamples - 1);
  const double f = x - i;
  const double at = (1.0 - f) * arc_length_[static_cast<std::size_t>(i)] + f * arc_length_[static_cast<std::size_t>(i + 1)];
  return std::max(arc_length_.back() - at, 0.0);
}

void Controller::reset(double t_start) noexcept {
  t_start_ = std::isfinite(t_start) ? t_start : 0.0;
  t_prev_ = t_start_;
  tau_prev_ = 0.0;
  tau_reached_ = 0.0;
  arrived_ = false;
  started_ = false;
  warm_valid_ = false;
  eta_.setZero();
  estimate_.setZero();
  v_prev_.setZero();
  mu_applied_prev_.setZero();
  speed_integral_ = 0.0;
  integrate_prev_ = false;
}

void Controller::set_time_source(TimeSource source) noexcept {
  if (source != config_.time_source) warm_valid_ = false;  // re-project globally next step
  config_.time_source = source;
}

Status Controller::step(double t, const Vec7& z, ControlOutput& out) noexcept {
  const VehicleParams& vehicle = command_vehicle_;
  const Gains& k = config_.gains;
  const Trajectory& trajectory = projector_.trajectory();

  if (!std::isfinite(t) || !z.allFinite()) {
    out.command = AttitudeCommand{vehicle.hover_thrust(), 0.0, 0.0, 0.0};
    out.tau = tau_prev_;
    out.z_ref = trajectory.state(tau_prev_);
    out.mu.setZero();
    out.mu_applied.setZero();
    out.integral = eta_;
    out.lyapunov = 0.0;
    out.projection = ProjectionResult{};
    out.projection.tau = tau_prev_;
    out.projection.status = ProjectionStatus::invalid_input;
    out.status = Status::invalid_input;
    return out.status;
  }

  // The observer takes the integrator's place: eta stays 0, so pi projects z itself and the
  // law is the PD part with the feedforward (P_z is a Lyapunov matrix of that PD loop too,
  // docs/disturbance-rejection.md).
  const bool integral =
      k.has_integral() && config_.disturbance_rejection != DisturbanceRejection::observer;
  Status status = Status::ok;

  // The reference time: the only line where tracking and maneuver regulation differ.
  double tau;
  if (config_.time_source == TimeSource::clock) {
    tau = t - t_start_;
    out.projection = ProjectionResult{};
    out.projection.tau = tau;
    out.projection.cost = projector_.cost(z, tau);
  } else {
    Vec7 query = z;
    if (integral && config_.project_with_integral) query.noalias() += metric_.integral_shift * eta_;
    const double T = trajectory.duration();
    // Start-up and recovery search globally, ties broken toward the clock.
    out.projection = warm_valid_ ? projector_.project_warm(query, tau_prev_)
                                 : projector_.project_global(query, t - t_start_);
    // No rewind past max_rewind behind the furthest point reached (finite maneuvers).
    // (Past the end tau runs on with the clock; the floor stays below the end.)
    const double floor = std::min(tau_reached_, T) - config_.max_rewind;
    if (warm_valid_ && !trajectory.periodic() && out.projection.tau < floor) {
      const int evaluations = out.projection.evaluations;
      out.projection = projector_.project_after(query, floor);
      out.projection.evaluations += evaluations;
      status |= Status::rewind_held;
    }
    // Arrival: near the end point with less than arrival_radius of path left, the clock
    // finishes the maneuver (below), as at a rest point.
    if (!arrived_ && warm_valid_ && !trajectory.periodic() && config_.arrival_radius > 0.0 &&
        (z.segment<3>(zi::p) - end_position_).norm() <= config_.arrival_radius &&
        remaining_length(out.projection.tau) <= config_.arrival_radius)
      arrived_ = true;
    tau = out.projection.tau;
    status |= status_of(out.projection.status);
    // Progress is what pi found, not where the rest rule below let the clock take tau: a
    // vehicle held back at a rest point must not be barred from its own position.
    if (!warm_valid_ || tau > tau_reached_) tau_reached_ = tau;
  }

  // Past the end of a finite maneuver the reference is its end point at rest.
  FlatOutput ref;
  const auto reference_at = [&](double s) {
    const bool past_end =
        !trajectory.periodic() &&
        (s > trajectory.duration() || out.projection.status == ProjectionStatus::clamped_end);
    trajectory.evaluate(past_end ? trajectory.duration() + 1.0 : s, ref);
  };
  reference_at(tau);
  if (config_.time_source == TimeSource::projection && warm_valid_ &&
      (arrived_ || ref.v.norm() < config_.rest_speed) && t > t_prev_) {
    const double advanced = tau_prev_ + (t - t_prev_);
    if (advanced > tau) {
      tau = advanced;
      reference_at(tau);
    }
    status |= arrived_ ? Status::arrived : Status::reference_at_rest;
  }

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
  out.integral = eta_;
  out.feedforward = feedforward;
  out.status = status;
  t_prev_ = t;
  tau_prev_ = tau;
  started_ = true;
  warm_valid_ = true;
  return status;
}

}  // namespace manreg
