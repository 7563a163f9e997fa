#include "manreg/controller.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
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
}

bool Controller::output_finite(const ControlOutput& out) noexcept {
  return std::isfinite(out.command.thrust) && std::isfinite(out.command.roll) &&
         std::isfinite(out.command.pitch) && std::isfinite(out.command.yaw_rate) &&
         std::isfinite(out.tau) && out.z_ref.allFinite() && out.mu.allFinite() &&
         out.mu_applied.allFinite() && out.integral.allFinite() && std::isfinite(out.lyapunov) &&
         std::isfinite(out.projection.tau) && std::isfinite(out.projection.cost) &&
         std::isfinite(out.projection.gradient);
}

void Controller::write_safe_hover(ControlOutput& out, Status status) const noexcept {
  out.command = AttitudeCommand{command_vehicle_.hover_thrust(), 0.0, 0.0, 0.0};
  out.tau = tau_prev_;
  out.z_ref = projector_.trajectory().state(tau_prev_);
  out.mu.setZero();
  out.mu_applied.setZero();
  out.integral = eta_;
  out.lyapunov = 0.0;
  out.projection = ProjectionResult{};
  out.projection.tau = tau_prev_;
  out.projection.status = ProjectionStatus::invalid_input;
  out.status = status;
}

void Controller::set_time_source(TimeSource source) noexcept {
  if (source != config_.time_source) warm_valid_ = false;  // re-project globally next step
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
  const Vec3 eta_before = eta_;  // the final guard restores it

  const bool integral = k.has_integral();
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

  out.mu.head<3>() = ref.a - k.kp.cwiseProduct(e_p) - k.kd.cwiseProduct(e_v);
  if (integral) out.mu.head<3>() -= k.ki.cwiseProduct(eta_);
  out.mu[3] = ref.yaw_rate - k.kpsi * e_psi;
  status |= feedback_linearize(command_limits_, z[zi::psi], out.mu, out.command, &out.mu_applied);

  // Lyapunov function of the error dynamics, with the integrator state when present.
  Vec7 e;
  e << e_p, e_v, e_psi;
  out.lyapunov = e.dot(metric_.P_z * e);
  if (integral) {
    out.lyapunov += eta_.dot(metric_.P_eta * eta_) + 2.0 * eta_.dot(metric_.P_eta_z * e);
  }

  // Integrator (forward Euler over the time since the last step), clamped.
  if (integral && started_) {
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
  out.status = status;
  // Last line: no non-finite value leaves with a success status (a cost or a command that
  // overflowed for z near 1e154, extreme gains). The state stays that of the last good step.
  if (!output_finite(out)) {
    eta_ = eta_before;
    write_safe_hover(out, Status::non_finite_output | (status & Status::invalid_input));
    return out.status;
  }
  t_prev_ = t;
  tau_prev_ = tau;
  started_ = true;
  warm_valid_ = true;
  return status;
}

}  // namespace manreg
