#include "manreg/controller.hpp"

#include <algorithm>
#include <cmath>
#include <initializer_list>
#include <optional>
#include <utility>

#include "cold.hpp"
#include "manreg/real.hpp"
#include "require.hpp"

// The step's parts are functions for reading, one body for the compiler (as when written
// inline: the calls cost the step 3 % of its instructions).
#if defined(__GNUC__)
#define MANREG_STEP_PART inline __attribute__((always_inline))
#else
#define MANREG_STEP_PART inline
#endif

namespace manreg {
inline namespace MANREG_ABI {

namespace {

// The part of f along the unit tangent t stays within [-limit, limit].
void bound_along_path(Vec3& f, const Vec3& tangent, Real limit, Status& status) noexcept {
  const Real along = tangent.dot(f);
  if (along > limit || along < -limit) {
    f.noalias() += ((along > limit ? limit : -limit) - along) * tangent;
    status |= Status::integrator_saturated;
  }
}

// Each component of x within [-limit_i, limit_i].
void clamp_each(Vec3& x, const Vec3& limit, Status& status) noexcept {
  for (int i = 0; i < 3; ++i) {
    if (x[i] > limit[i] || x[i] < -limit[i]) {
      x[i] = x[i] > limit[i] ? limit[i] : -limit[i];
      status |= Status::integrator_saturated;
    }
  }
}

const std::shared_ptr<const ManeuverModel>& not_null(
    const std::shared_ptr<const ManeuverModel>& m) {
  if (!m) {
    ConfigError e;
    Controller::create(m, e);  // the error value, so that both paths say the same
    detail::raise(e);
  }
  return m;
}

}  // namespace

Controller::Controller(Trajectory trajectory, const ControllerConfig& config)
    : Controller(ManeuverModel::make(std::move(trajectory), config)) {}

Controller::Controller(std::shared_ptr<const ManeuverModel> model)
    : model_(std::move(not_null(model))), time_(model_, model_->config().reference_time_rules()) {}

MANREG_COLD std::optional<Controller> Controller::create(Trajectory trajectory,
                                                         const ControllerConfig& config,
                                                         ConfigError& error) {
  std::shared_ptr<const ManeuverModel> model =
      ManeuverModel::create(std::move(trajectory), config, error);
  if (!model) return std::nullopt;
  return create(std::move(model), error);
}

MANREG_COLD std::optional<Controller> Controller::create(std::shared_ptr<const ManeuverModel> model,
                                                         ConfigError& error) {
  if (!model) {
    detail::Message m;
    error = detail::error_text("model", 0.0, m << "Controller: the ManeuverModel is null",
                               ErrorCode::null_argument);
    return std::nullopt;
  }
  error = {};
  return std::optional<Controller>(Controller(std::move(model)));
}

ControllerConfig Controller::config() const {
  ControllerConfig c = model_->config();
  c.time_source = time_.source();
  return c;
}

Real Controller::remaining_length(Real tau) const noexcept { return time_.remaining_length(tau); }

void Controller::reset(Real t_start) noexcept {
  law_ = LawState{};
  law_.t_start = std::isfinite(t_start) ? t_start : 0.0;
  law_.t_prev = law_.t_start;
  time_.reset(law_.t_start);
}

Status Controller::reset(Real t_start, const Vec7& z) noexcept {
  reset(t_start);
  if (!z.allFinite()) return Status::invalid_input;
  switch (time_.seed(model_->projector(), z)) {
    case ProjectionStatus::invalid_input:
      return Status::invalid_input;
    case ProjectionStatus::not_converged:
      return Status::projection_not_converged;
    default:
      return Status::ok;
  }
}

bool Controller::output_finite(const ControlOutput& out) noexcept {
  // x * 0 is (+-)0 for a finite x and NaN for an infinite or NaN one: a sum of those is 0
  // exactly when every value is finite, one multiply and add a value instead of a compare
  // and a branch.
  const auto zero = [](const auto& v) { return (v.array() * Real(0)).sum(); };
  Real sum = zero(out.z_ref) + zero(out.mu) + zero(out.mu_applied) + zero(out.integral) +
             zero(out.feedforward);
  for (const Real x : {out.command.thrust, out.command.roll, out.command.pitch,
                       out.command.yaw_rate, out.tau, out.yaw_setpoint, out.lyapunov,
                       out.projection.tau, out.projection.cost, out.projection.gradient})
    sum += x * Real(0);
  return sum == Real(0);
}

void Controller::write_safe_hover(ControlOutput& out, Status status) const noexcept {
  out.command = AttitudeCommand{model_->command_vehicle().hover_thrust(), 0.0, 0.0, 0.0};
  out.tau = time_.tau();
  out.z_ref = model_->trajectory().state(time_.tau());
  out.yaw_setpoint = out.z_ref[zi::psi];
  out.mu.setZero();
  out.mu_applied.setZero();
  out.integral = law_.eta;
  out.feedforward.setZero();
  out.lyapunov = 0.0;
  out.projection = ProjectionResult{};
  out.projection.tau = time_.tau();
  out.projection.status = ProjectionStatus::invalid_input;
  out.status = status;
}

void Controller::set_time_source(TimeSource source) noexcept {
  time_.set_source(source);  // a changed law re-initializes on the next step
}

MANREG_STEP_PART Vec3 Controller::disturbance_feedforward(const Vec7& z, const FlatOutput& ref,
                                                          const Vec3& e_v, Real dt,
                                                          Status& status) noexcept {
  // Along the path direction t (z_d'(tau)) f stays within along_path_limit, so that a hand
  // holding the vehicle back outpushes it (docs/disturbance-rejection.md).
  const ControllerConfig& config = model_->config();
  const Real speed_ref = ref.v.norm();
  const Vec3 tangent = speed_ref > 1e-9 ? Vec3(ref.v / speed_ref) : Vec3::Zero();
  const bool integrate = law_.started && dt > 0.0 && law_.integrate_prev;
  if (config.disturbance_rejection == DisturbanceRejection::observer) {
    // d_hat' = L (v' - mu_applied - d_hat), one Euler step over the interval just flown.
    Vec3& estimate = law_.estimate;
    if (integrate) {
      const Vec3 v = z.segment<3>(zi::v);
      estimate.noalias() +=
          config.observer_bandwidth * ((v - law_.v_prev) - dt * (law_.mu_applied_prev + estimate));
    }
    // Anti-windup: the per-axis box, the along-path bound, and if moving along the path left
    // the box (a tangent with components of both signs), a uniform scale back into it (which
    // keeps the along-path bound).
    clamp_each(estimate, config.feedforward_limit, status);
    bound_along_path(estimate, tangent, config.along_path_limit, status);
    Real scale = 1.0;
    for (int i = 0; i < 3; ++i) {
      const Real size = std::abs(estimate[i]);
      if (size > config.feedforward_limit[i])
        scale = std::min(scale, config.feedforward_limit[i] / size);
    }
    if (scale < 1.0) {
      estimate *= scale;
      status |= Status::integrator_saturated;
    }
    return estimate;
  }
  if (config.disturbance_rejection == DisturbanceRejection::split_integrator) {
    // Along the path the projection removes the position error; the speed error's integral
    // takes its place with tracking's position gain (a PI speed loop), bounded.
    const Real gain = config.gains.kp.head<2>().minCoeff();
    if (integrate) law_.speed_integral += dt * tangent.dot(e_v);
    const Real lim = config.along_path_limit / gain;
    if (law_.speed_integral > lim || law_.speed_integral < -lim) {
      law_.speed_integral = law_.speed_integral > lim ? lim : -lim;
      status |= Status::integrator_saturated;
    }
    return gain * law_.speed_integral * tangent;
  }
  return Vec3::Zero();
}

MANREG_STEP_PART void Controller::update_integrators(const Vec7& z, const Vec3& e_p, Real dt,
                                                     Status command_status, const Vec4& mu_applied,
                                                     bool integral, Status& status) noexcept {
  // Conditional integration: near the path and with the command achieved.
  const ControllerConfig& config = model_->config();
  const bool saturated =
      has(command_status,
          Status::thrust_saturated_high | Status::thrust_saturated_low | Status::tilt_saturated);
  const bool integrate_now = config.disturbance_rejection == DisturbanceRejection::paper ||
                             (!saturated && e_p.norm() <= config.integration_band);
  law_.v_prev = z.segment<3>(zi::v);
  law_.mu_applied_prev = mu_applied.head<3>();
  law_.integrate_prev = integrate_now;
  // eta (forward Euler over the time since the last step), clamped.
  if (integral && law_.started && integrate_now && dt > 0.0) {
    law_.eta += dt * e_p;
    clamp_each(law_.eta, config.integral_limit, status);
  }
}

MANREG_STEP_PART Real Controller::lyapunov(const Vec7& e, bool integral) const noexcept {
  // e^T P_z e (+ eta^T P_eta eta + 2 eta^T P_eta,z e) by axis: lyapunov_metric's P couples
  // only an axis's [eta_i, e_p,i, e_v,i] (and psi alone), 22 of the dense form's 91 products.
  const LyapunovMetric& metric = model_->metric();
  Real V = state_cost(metric, e);
  if (!integral) return V;
  for (int i = 0; i < 3; ++i) {
    const Real p = e[zi::p + i], v = e[zi::v + i], eta = law_.eta[i];
    V += metric.P_eta(i, i) * eta * eta +
         2.0 * eta * (metric.P_eta_z(i, zi::p + i) * p + metric.P_eta_z(i, zi::v + i) * v);
  }
  return V;
}

MANREG_STEP_PART bool Controller::valid_input(Real t, const Vec7& z) const noexcept {
  // A time whose distance to the start or to the previous step overflows (t = -1e308 then
  // 1e308) is as invalid as a non-finite one.
  return std::isfinite(t) && std::isfinite(t - law_.t_start) &&
         (!law_.started || std::isfinite(t - law_.t_prev)) && z.allFinite();
}

Status Controller::step(Real t, const Vec7& z, ControlOutput& out) noexcept {
  if (!valid_input(t, z)) {  // the safe hover, nothing of the state changed
    write_safe_hover(out, Status::invalid_input);
    return out.status;
  }
  // The final guard restores these: a refused step leaves the state of the last good one.
  const LawState law_before = law_;
  const ReferenceTime::Progress time_before = time_.progress();
  const ManeuverModel& model = *model_;
  const Gains& k = model.config().gains;
  Status status = Status::ok;

  // The reference time: the only line where tracking and maneuver regulation differ.
  FlatOutput ref;
  const Real tau = time_.next(model.projector(), t, z, law_.eta, ref, out.projection, status);

  // The law at z_d(tau): PD (+ I) on the error, the disturbance feedforward f, then the
  // feedback linearization. The observer takes the integrator's place: eta stays 0, so pi
  // projects z itself (P_z is a Lyapunov matrix of that PD loop too).
  const bool integral =
      k.has_integral() && model.config().disturbance_rejection != DisturbanceRejection::observer;
  const Vec3 e_p = z.segment<3>(zi::p) - ref.p;
  const Vec3 e_v = z.segment<3>(zi::v) - ref.v;
  const Real e_psi = wrap_angle(z[zi::psi] - ref.yaw);
  const Real dt = law_.started ? t - law_.t_prev : 0.0;
  const Vec3 feedforward = disturbance_feedforward(z, ref, e_v, dt, status);
  out.mu.head<3>() = ref.a - k.kp.cwiseProduct(e_p) - k.kd.cwiseProduct(e_v) - feedforward;
  if (integral) out.mu.head<3>() -= k.ki.cwiseProduct(law_.eta);
  out.mu[3] = ref.yaw_rate - k.kpsi * e_psi;
  const Status command_status =
      feedback_linearize(model.command_limits(), z[zi::psi], out.mu, out.command, &out.mu_applied);
  status |= command_status;
  Vec7 e;
  e << e_p, e_v, e_psi;
  out.lyapunov = lyapunov(e, integral);  // with the integrator state before this step's update
  update_integrators(z, e_p, dt, command_status, out.mu_applied, integral, status);

  out.tau = tau;
  out.z_ref << ref.p, ref.v, ref.yaw;
  out.yaw_setpoint = ref.yaw;
  out.integral = law_.eta;
  out.feedforward = feedforward;
  out.status = status;
  // Last line: no non-finite value leaves with a success status (a cost or a command that
  // overflowed for z near 1e154, extreme gains). The state stays that of the last good step.
  if (!output_finite(out)) {
    law_ = law_before;
    time_.restore(time_before);
    write_safe_hover(out, Status::non_finite_output | (status & Status::invalid_input));
    return out.status;
  }
  law_.t_prev = t;
  law_.started = true;
  return status;
}

}  // namespace MANREG_ABI
}  // namespace manreg
