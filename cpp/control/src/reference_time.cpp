#include "manreg/reference_time.hpp"

#include <algorithm>
#include <cmath>

#include "manreg/maneuver_model.hpp"
#include "manreg/real.hpp"

namespace manreg {
inline namespace MANREG_ABI {

namespace {

Status status_of(ProjectionStatus s) noexcept {
  switch (s) {
    case ProjectionStatus::converged:
      return Status::ok;
    case ProjectionStatus::clamped_start:
    case ProjectionStatus::clamped_end:
      return Status::projection_clamped;
    case ProjectionStatus::degenerate:
      return Status::projection_degenerate;
    case ProjectionStatus::fell_back_to_global:
      return Status::projection_fallback;
    case ProjectionStatus::not_converged:
      return Status::projection_not_converged;
    case ProjectionStatus::invalid_input:
      return Status::invalid_input;
  }
  return Status::ok;
}

Real clamp(Real x, Real lo, Real hi) noexcept { return std::min(std::max(x, lo), hi); }

// z - z_d for the reference r, the yaw error wrapped (inlined: a step's hot path).
#if defined(__GNUC__)
__attribute__((always_inline))
#endif
inline Vec7
error_to(const Vec7& z, const FlatOutput& r) noexcept {
  Vec7 e;
  e << z.segment<3>(zi::p) - r.p, z.segment<3>(zi::v) - r.v, wrap_angle(z[zi::psi] - r.yaw);
  return e;
}

}  // namespace

Real ReferenceTime::rate() const noexcept {
  if (rules_.source == TimeSource::time_stretch || rules_.source == TimeSource::update_law)
    return rate_;
  return step_dt_ > 0.0 ? step_dtau_ / step_dt_ : 1.0;
}

const char* to_string(TimeSource source) noexcept {
  switch (source) {
    case TimeSource::clock:
      return "clock";
    case TimeSource::projection:
      return "projection";
    case TimeSource::time_stretch:
      return "time_stretch";
    case TimeSource::leash:
      return "leash";
    case TimeSource::update_law:
      return "update_law";
  }
  return "";
}

ProjectorOptions with_branch_hysteresis(const ProjectorOptions& options, Real branch_hysteresis,
                                        const LyapunovMetric& metric) noexcept {
  ProjectorOptions raised = options;
  const Real weight = metric.P_z.diagonal().head<3>().minCoeff();
  const Real cost = branch_hysteresis * branch_hysteresis * weight;
  raised.hysteresis_cost = std::max(raised.hysteresis_cost, cost);
  return raised;
}

ReferenceTime::ReferenceTime(const std::shared_ptr<const ManeuverModel>& model,
                             const ReferenceTimeRules& rules)
    : rules_(rules),
      metric_(model, &model->metric()),  // aliases: they share the model's ownership
      path_(model, &model->arc_length()),
      duration_(path_->duration()),
      periodic_(path_->periodic()) {}

ReferenceTime::ReferenceTime(const Trajectory& trajectory, const ReferenceTimeRules& rules,
                             const LyapunovMetric& metric)
    : rules_(rules),
      metric_(std::make_shared<const LyapunovMetric>(metric)),
      path_(std::make_shared<const ArcLengthTable>(trajectory)),
      duration_(path_->duration()),
      periodic_(path_->periodic()) {}

Real ReferenceTime::remaining_length(Real tau) const noexcept {
  return path_->remaining_length(tau);
}

void ReferenceTime::reset(Real t_start) noexcept {
  t_start_ = std::isfinite(t_start) ? t_start : 0.0;
  t_prev_ = t_start_;
  tau_prev_ = 0.0;
  tau_projected_ = 0.0;
  tau_reached_ = 0.0;
  rate_ = 1.0;
  step_dt_ = step_dtau_ = 0.0;
  arrived_ = false;
  warm_ = false;
  seeded_ = false;
}

ProjectionStatus ReferenceTime::seed(const Projector& projector, const Vec7& z) noexcept {
  if (rules_.source != TimeSource::projection && rules_.source != TimeSource::leash)
    return ProjectionStatus::converged;  // nothing to project ahead
  // As the first step would: ties toward the clock's tau at the start (0); eta = 0 there.
  const ProjectionResult r = projector.project_global(z, 0.0);
  if (r.status == ProjectionStatus::invalid_input || r.status == ProjectionStatus::not_converged)
    return r.status;  // the first step searches globally itself
  tau_projected_ = tau_reached_ = r.tau;
  seeded_ = true;
  return r.status;
}

void ReferenceTime::set_source(TimeSource source) noexcept {
  if (source != rules_.source) warm_ = seeded_ = false;
  rules_.source = source;
}

void ReferenceTime::project(const Projector& projector, Real t, const Vec7& z, const Vec3& eta,
                            ProjectionResult& projection, Status& status) noexcept {
  Vec7 query = z;
  if (rules_.integral && rules_.project_with_integral)
    query.noalias() += metric_->integral_shift * eta;
  // Start-up and recovery search globally, ties broken toward the clock.
  projection = warm_ || seeded_ ? projector.project_warm(query, tau_projected_)
                                : projector.project_global(query, t - t_start_);
  // No rewind past max_rewind behind the furthest point reached (finite maneuvers).
  // (Past the end tau runs on with the clock; the floor stays below the end.)
  const Real floor = std::min(tau_reached_, duration_) - rules_.max_rewind;
  if (warm_ && !periodic_ && projection.tau < floor) {
    const int evaluations = projection.evaluations;
    projection = projector.project_after(query, floor);
    projection.evaluations += evaluations;
    status |= Status::rewind_held;
  }
  // Arrival: near the end point with less than arrival_radius of path left, the clock
  // finishes the maneuver, as at a rest point.
  if (rules_.source == TimeSource::projection && !arrived_ && warm_ && !periodic_ &&
      rules_.arrival_radius > 0.0 &&
      (z.segment<3>(zi::p) - path_->end_position()).norm() <= rules_.arrival_radius &&
      remaining_length(projection.tau) <= rules_.arrival_radius)
    arrived_ = true;
  status |= status_of(projection.status);
  tau_projected_ = projection.tau;
  // Progress is what pi found, not where the rest rule let the clock take tau: a vehicle
  // held back at a rest point must not be barred from its own position.
  if (!warm_ || projection.tau > tau_reached_) tau_reached_ = projection.tau;
}

Real ReferenceTime::stretch_rate(const Vec7& z) const noexcept {
  // PX4 PositionSmoothing::_generateTrajectory: drone_to_trajectory = p_ref - p; each axis
  // group is stretched only while the reference leads the vehicle (dot with v_ref >= 0).
  const Vec3 d = prev_ref_.p - z.segment<3>(zi::p);
  Real s_xy = 1.0, s_z = 1.0;
  if (rules_.stretch_xy_error_max > 0.0 && d.head<2>().dot(prev_ref_.v.head<2>()) >= 0.0)
    s_xy = 1.0 - clamp(d.head<2>().norm() / rules_.stretch_xy_error_max, 0.0, 1.0);
  if (rules_.stretch_z_error_max > 0.0 && d[2] * prev_ref_.v[2] >= 0.0)
    s_z = 1.0 - clamp(std::abs(d[2]) / rules_.stretch_z_error_max, 0.0, 1.0);
  return std::min(s_xy, s_z);  // one path parameter: the slower axis group sets it
}

Real ReferenceTime::update_rate(const Trajectory& trajectory, const Vec7& z, const Vec3& eta,
                                Real tau) noexcept {
  // V = e^T P_z e (+ eta^T P_eta eta + 2 eta^T P_eta,z e), e = z - z_d(tau):
  // dV/dtau = -2 (P_z e + P_eta,z^T eta)^T z_d'(tau), z_d' = [v_d; a_d; yaw_rate_d],
  // at the clock's prediction of tau (z is measured now, not a step ago).
  trajectory.evaluate_law(!periodic_ && tau > duration_ ? duration_ + 1.0 : tau, predicted_);
  const FlatOutput& r = predicted_;
  const Vec7 e = error_to(z, r);
  Vec7 dz;
  dz << r.v, r.a, r.yaw_rate;
  Vec7 g = metric_->P_z * e;
  if (rules_.integral) g.noalias() += metric_->P_eta_z.transpose() * eta;
  const Real dV_dtau = -2.0 * g.dot(dz);
  const Real rate = 1.0 - rules_.update_gain * dV_dtau;
  return std::isfinite(rate) ? clamp(rate, 0.0, rules_.update_rate_max) : 0.0;
}

Real ReferenceTime::next(const Projector& projector, Real t, const Vec7& z, const Vec3& eta,
                         FlatOutput& ref, ProjectionResult& projection, Status& status) noexcept {
  const Trajectory& trajectory = projector.trajectory();
  const TimeSource source = rules_.source;
  Real tau;
  switch (source) {
    case TimeSource::projection:
    case TimeSource::leash:
      project(projector, t, z, eta, projection, status);
      tau = projection.tau;
      if (source == TimeSource::leash) {
        const Real dt = warm_ && t > t_prev_ ? t - t_prev_ : 0.0;
        tau = std::min(warm_ ? tau_prev_ + dt : t - t_start_, projection.tau + rules_.leash_time);
      }
      break;
    case TimeSource::time_stretch:
    case TimeSource::update_law: {
      const Real dt = warm_ && t > t_prev_ ? t - t_prev_ : 0.0;
      rate_ = !warm_ ? 1.0
              : source == TimeSource::time_stretch
                  ? stretch_rate(z)
                  : update_rate(trajectory, z, eta, tau_prev_ + dt);
      tau = warm_ ? tau_prev_ + rate_ * dt : t - t_start_;
      break;
    }
    case TimeSource::clock:
    default:
      tau = t - t_start_;
      break;
  }

  // Past the end of a finite maneuver the reference is its end point at rest.
  const bool projected = source == TimeSource::projection;
  const auto reference_at = [&](Real s) {
    const bool past_end =
        !periodic_ &&
        (s > duration_ || (projected && projection.status == ProjectionStatus::clamped_end));
    trajectory.evaluate_law(past_end ? duration_ + 1.0 : s, ref);
  };
  reference_at(tau);
  if (source != TimeSource::projection && source != TimeSource::leash) {
    // The cost at the reference this law flies to (past the end: its end point at rest),
    // from the reference just evaluated.
    projection = ProjectionResult{};
    projection.tau = tau;
    projection.cost = state_cost(*metric_, error_to(z, ref));
  }
  if (projected && warm_ && (arrived_ || ref.v.norm() < rules_.rest_speed) && t > t_prev_) {
    const Real advanced = tau_prev_ + (t - t_prev_);
    if (advanced > tau) {
      tau = advanced;
      reference_at(tau);
      if (!arrived_) tau_projected_ = tau;
    }
    status |= arrived_ ? Status::arrived : Status::reference_at_rest;
  }
  // The laws without a rate of their own: rate() divides these on demand.
  step_dt_ = warm_ ? t - t_prev_ : 0.0;
  step_dtau_ = tau - tau_prev_;

  t_prev_ = t;
  tau_prev_ = tau;
  if (source == TimeSource::time_stretch) prev_ref_ = ref;  // the only law that reads it
  warm_ = true;
  return tau;
}

}  // namespace MANREG_ABI
}  // namespace manreg
