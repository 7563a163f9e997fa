#include "manreg/disturbance.hpp"
#include "clones.hpp"
#include "require.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>

namespace manreg {

namespace {

using detail::require;
bool finite_non_negative(double x) { return std::isfinite(x) && x >= 0.0; }
bool finite_positive(double x) { return std::isfinite(x) && x > 0.0; }

// Bounds on what a disturbance can be, so that a run stays in floating-point range (a
// 1e300 m/s wind, a thrust scaled by 1e300 are unit errors): see the validate() messages.
constexpr double kMaxWindSpeed = 100.0;       // m/s
constexpr double kMaxDragCoefficient = 10.0;  // N s/m
constexpr double kMaxModelScale = 100.0;      // mass_scale in [1/100, 100], thrust_scale <= 100

// Largest |eigenvalue| of m x'' + c x' + k x = 0.
double spring_damper_speed(double k, double c, double m) {
  const double a = c / m, b = k / m;
  const double disc = a * a - 4.0 * b;
  return disc <= 0.0 ? std::sqrt(b) : 0.5 * (a + std::sqrt(disc));
}

const char* kind_name(const Disturbance& d) {
  switch (d.index()) {
    case 0:
      return "Hold";
    case 1:
      return "Payload";
    case 2:
      return "Wind";
    default:
      return "ModelMismatch";
  }
}

}  // namespace

void Hold::validate() const {
  require(std::isfinite(start) && start >= 0.0, "Hold.start", start, "must be finite and >= 0");
  require(!std::isnan(end) && end > start, "Hold.end", end, "must be greater than start");
  if (point) {
    for (int i = 0; i < 3; ++i)
      require(std::isfinite((*point)[i]), "Hold.point", (*point)[i], "must be finite");
  }
  require(finite_non_negative(stiffness), "Hold.stiffness", stiffness, "must be finite and >= 0");
  require(finite_non_negative(damping), "Hold.damping", damping, "must be finite and >= 0");
  require(finite_non_negative(angular_damping), "Hold.angular_damping", angular_damping,
          "must be finite and >= 0");
  require(!std::isnan(force_limit) && force_limit > 0.0, "Hold.force_limit", force_limit,
          "must be positive (inf allowed)");
}

void Payload::validate() const {
  require(finite_positive(mass), "Payload.mass", mass, "must be positive and finite");
  require(finite_non_negative(friction_coefficient), "Payload.friction_coefficient",
          friction_coefficient, "must be finite and >= 0");
  require(finite_positive(thread_length), "Payload.thread_length", thread_length,
          "must be positive and finite");
  if (box_position) {
    for (int i = 0; i < 3; ++i)
      require(std::isfinite((*box_position)[i]), "Payload.box_position", (*box_position)[i],
              "must be finite");
  }
  require(std::isfinite(floor_altitude), "Payload.floor_altitude", floor_altitude,
          "must be finite");
  require(finite_positive(thread_stiffness), "Payload.thread_stiffness", thread_stiffness,
          "must be positive and finite");
  require(finite_non_negative(thread_damping_ratio), "Payload.thread_damping_ratio",
          thread_damping_ratio, "must be finite and >= 0");
}

void Wind::validate() const {
  for (int i = 0; i < 3; ++i)
    require(std::isfinite(mean[i]), "Wind.mean", mean[i], "must be finite");
  require(finite_non_negative(gust_intensity), "Wind.gust_intensity", gust_intensity,
          "must be finite and >= 0");
  require(mean.norm() <= kMaxWindSpeed, "Wind.mean (|mean|)", mean.norm(),
          "must be at most 100 m/s (a wind faster than any storm is a wrong unit, not a test)");
  require(gust_intensity <= kMaxWindSpeed, "Wind.gust_intensity", gust_intensity,
          "must be at most 100 m/s");
  require(finite_positive(length_scale), "Wind.length_scale", length_scale,
          "must be positive and finite");
  require(finite_non_negative(drag_coefficient), "Wind.drag_coefficient", drag_coefficient,
          "must be finite and >= 0");
  require(drag_coefficient <= kMaxDragCoefficient, "Wind.drag_coefficient", drag_coefficient,
          "must be at most 10 N s/m (a Crazyflie's is 7.7e-3)");
}

void ModelMismatch::validate() const {
  require(finite_positive(mass_scale), "ModelMismatch.mass_scale", mass_scale,
          "must be positive and finite");
  require(mass_scale >= 1.0 / kMaxModelScale && mass_scale <= kMaxModelScale,
          "ModelMismatch.mass_scale", mass_scale, "must be in [0.01, 100]");
  require(finite_positive(thrust_scale), "ModelMismatch.thrust_scale", thrust_scale,
          "must be positive and finite");
  require(thrust_scale <= kMaxModelScale, "ModelMismatch.thrust_scale", thrust_scale,
          "must be at most 100 (0 < thrust_scale: weak motors are allowed)");
  for (int i = 0; i < 3; ++i) {
    require(std::isfinite(attitude_bias[i]), "ModelMismatch.attitude_bias", attitude_bias[i],
            "must be finite");
    require(std::abs(attitude_bias[i]) <= kPi, "ModelMismatch.attitude_bias", attitude_bias[i],
            "must be within [-pi, pi] rad");
  }
}

// ---------------------------------------------------------------------------------------------

// The ziggurat of f(x) = exp(-x^2 / 2) on x >= 0: kZigguratLayers strips of equal area v.
// Strip 0 is [0, x[0]] x [0, f(r)] (x[0] = v / f(r), x[1] = r: the rectangle under the curve
// plus the tail beyond r); strip i >= 1 is [0, x[i]] x [f(x[i]), f(x[i+1])], x[N] = 0. A point
// uniform in a uniformly chosen strip is uniform under the curve once the strips' parts above
// it are rejected: |x| < x[i+1] is always under it (about 99 % of draws), strip 0 beyond r
// samples the tail (Marsaglia's exponential rejection), the wedges test y < f(x).
const NormalRng::Ziggurat& NormalRng::ziggurat() noexcept {
  static const Ziggurat table = [] {
    Ziggurat t{};
    const int n = kZigguratLayers;
    const double r = kZigguratR;
    const double fr = std::exp(-0.5 * r * r);
    t.area = r * fr + std::sqrt(0.5 * kPi) * std::erfc(r / std::sqrt(2.0));
    t.x[0] = t.area / fr;
    t.x[1] = r;
    t.f[0] = 0.0;  // strip 0 is never tested as a wedge
    t.f[1] = fr;
    for (int i = 1; i + 1 < n; ++i) {
      t.f[i + 1] = t.f[i] + t.area / t.x[i];
      t.x[i + 1] = std::sqrt(-2.0 * std::log(t.f[i + 1]));
    }
    t.x[n] = 0.0;
    t.f[n] = 1.0;
    for (int i = 0; i <= n; ++i) t.x_u[i] = t.x[i] * 0x1.0p-52;
    return t;
  }();
  return table;
}

double NormalRng::normal_edge(int strip, double u, double x) noexcept {
  if (strip == 0) {  // the tail beyond r: r + a, a ~ exp(r) conditioned by exp(-a^2 / 2)
    double a, b;
    do {
      a = -std::log(uniform()) / kZigguratR;
      b = -std::log(uniform());
    } while (b + b < a * a);
    return u < 0.0 ? -(kZigguratR + a) : kZigguratR + a;
  }
  const auto i = static_cast<std::size_t>(strip);
  const double y = table_->f[i] + uniform() * (table_->f[i + 1] - table_->f[i]);
  return y < std::exp(-0.5 * x * x) ? x : normal();
}

// ---------------------------------------------------------------------------------------------

DisturbanceSet::DisturbanceSet(const std::vector<Disturbance>& list, const VehicleParams& vehicle,
                               double dt)
    : gravity_(vehicle.gravity), dt_(dt) {
  require(finite_positive(dt), "physics step", dt, "must be positive and finite");
  // Mismatch first: the stiffness checks need the true mass.
  for (std::size_t i = 0; i < list.size(); ++i) {
    try {
      std::visit([](const auto& d) { d.validate(); }, list[i]);
    } catch (const std::invalid_argument& e) {
      detail::fail("disturbances[", i, "]: ", e.what());
    }
    if (const auto* m = std::get_if<ModelMismatch>(&list[i])) {
      mass_scale_ *= m->mass_scale;
      thrust_scale_ *= m->thrust_scale;
      attitude_bias_ += m->attitude_bias;
    }
  }
  // Several mismatches multiply: the product obeys the bounds of one.
  require(mass_scale_ >= 1.0 / kMaxModelScale && mass_scale_ <= kMaxModelScale,
          "disturbances: the combined ModelMismatch.mass_scale", mass_scale_,
          "must be in [0.01, 100]");
  require(thrust_scale_ <= kMaxModelScale, "disturbances: the combined ModelMismatch.thrust_scale",
          thrust_scale_, "must be at most 100");
  const double mass = vehicle.mass * mass_scale_;
  const double inertia_min = vehicle.inertia.minCoeff();

  for (std::size_t i = 0; i < list.size(); ++i) {
    const std::string where =
        "disturbances[" + std::to_string(i) + "] (" + kind_name(list[i]) + ").";
    auto too_fast = [&](const char* field, double value, double speed) {
      if (speed * dt <= 1.0) return;
      detail::fail(where, field, " = ", value, ": too stiff for the physics step ", dt,
                   " s (mode at ", speed,
                   " rad/s needs speed * dt <= 1; lower it or raise physics_rate)");
    };
    if (const auto* h = std::get_if<Hold>(&list[i])) {
      too_fast("stiffness", h->stiffness, spring_damper_speed(h->stiffness, h->damping, mass));
      too_fast("angular_damping", h->angular_damping, h->angular_damping / inertia_min);
      HoldRuntime r;
      r.config = *h;
      holds_.push_back(r);
    } else if (const auto* p = std::get_if<Payload>(&list[i])) {
      if (static_cast<int>(payloads_.size()) == kMaxPayloads)
        detail::fail(where, "count: at most ", kMaxPayloads, " payloads are supported");
      PayloadRuntime r;
      r.config = *p;
      const double reduced = p->mass * mass / (p->mass + mass);
      r.damping = 2.0 * p->thread_damping_ratio * std::sqrt(p->thread_stiffness * reduced);
      r.floor_z = -p->floor_altitude;
      too_fast("thread_stiffness", p->thread_stiffness,
               spring_damper_speed(p->thread_stiffness, r.damping, reduced));
      payloads_.push_back(r);
    } else if (const auto* w = std::get_if<Wind>(&list[i])) {
      WindRuntime r;
      r.config = *w;
      r.ahead.fill(Vec3::Zero());  // Eigen leaves them uninitialized; reset() draws them
      const double correlation_time = w->length_scale / std::max(w->mean.norm(), 1.0);
      // Sub-steps of at most 1 ms (1 us of slack for a rounded dt); h = dt at 1 kHz and above.
      r.substeps =
          std::min(kMaxGustSubsteps, std::max(1, static_cast<int>(std::ceil(dt / 1e-3 - 1e-3))));
      const double h = dt / r.substeps;
      r.decay = std::exp(-h / correlation_time);
      r.innovation = w->gust_intensity * std::sqrt(std::max(0.0, 1.0 - r.decay * r.decay));
      winds_.push_back(r);
    }
  }
}

void DisturbanceSet::reset(const Vec3& vehicle_position, Boxes& boxes) {
  // Check every box first, so that a throw leaves everything as it was.
  Boxes initial{};
  std::array<BoxContact, kMaxPayloads> contact{};
  const double floor_tolerance = 1e-9;
  for (std::size_t i = 0; i < payloads_.size(); ++i) {
    const PayloadRuntime& pl = payloads_[i];
    BoxState& box = initial[i];
    box.p = pl.config.box_position.value_or(
        Vec3(vehicle_position.x(), vehicle_position.y(), pl.floor_z));
    if (box.p.z() > pl.floor_z + floor_tolerance)
      detail::fail("Payload.box_position = [", box.p.transpose(),
                   "]: below its floor (floor_altitude ", pl.config.floor_altitude, ")");
    if (box.p.z() >= pl.floor_z - floor_tolerance) {
      box.p.z() = pl.floor_z;
      contact[i] = BoxContact::stuck;
    } else {
      contact[i] = BoxContact::airborne;
    }
    const double distance = (box.p - vehicle_position).norm();
    if (distance > pl.config.thread_length * (1.0 + 1e-9))
      detail::fail("Payload.thread_length = ", pl.config.thread_length,
                   ": shorter than the initial vehicle-box distance ", distance,
                   " m (the thread would start stretched)");
  }

  boxes = initial;
  for (std::size_t i = 0; i < payloads_.size(); ++i) {
    payloads_[i].contact = contact[i];
    payloads_[i].slide_direction.setZero();
  }
  for (auto& h : holds_) {
    h.active = false;
    h.captured = h.config.point.has_value();
    h.point = h.config.point.value_or(Vec3::Zero());
  }
  for (auto& w : winds_) {
    w.rng.reseed(w.config.seed);
    w.gust.setZero();
    w.last.setZero();
    w.next = 0;
    if (w.config.gust_intensity > 0.0) {
      // The first sub-step from the stationary law, the first step's others by the OU step.
      Vec3 g;
      for (int a = 0; a < 3; ++a) g[a] = w.config.gust_intensity * w.rng.normal();
      w.gust = g;
      if (w.innovation > 0.0) {
        Vec3 sum = g;
        for (int j = 1; j < w.substeps; ++j) {
          for (int a = 0; a < 3; ++a) g[a] = w.decay * g[a] + w.innovation * w.rng.normal();
          sum += g;
        }
        if (w.substeps > 1) w.gust = sum / static_cast<double>(w.substeps);
        w.last = g;
        fill_gusts(w);
      }
    }
  }
}

Vec3 DisturbanceSet::thread_force_on_box(const PayloadRuntime& payload, const Vec3& p,
                                         const Vec3& v, const BoxState& box) const noexcept {
  const Vec3 d = p - box.p;  // box toward vehicle
  const double length = d.norm();
  const double stretch = length - payload.config.thread_length;
  if (stretch <= 0.0 || !(length > 0.0)) return Vec3::Zero();
  const Vec3 u = d / length;
  const double stretch_rate = (v - box.v).dot(u);
  const double tension = payload.config.thread_stiffness * stretch + payload.damping * stretch_rate;
  return tension > 0.0 ? Vec3(tension * u) : Vec3::Zero();
}

double DisturbanceSet::thread_tension(int i, const Vec3& p, const Vec3& v,
                                      const Boxes& boxes) const noexcept {
  return thread_force_on_box(payloads_[i], p, v, boxes[i]).norm();
}

void DisturbanceSet::begin_step(double t, const Vec3& p, const Vec3& v, Boxes& boxes) noexcept {
  for (auto& h : holds_) {
    h.active = t >= h.config.start && t < h.config.end;
    if (h.active && !h.captured) {
      h.point = p;
      h.captured = true;
    }
  }
  for (std::size_t i = 0; i < payloads_.size(); ++i) {
    PayloadRuntime& pl = payloads_[i];
    BoxState& box = boxes[i];
    if (pl.contact == BoxContact::airborne) continue;
    const double m = pl.config.mass;
    const Vec3 pull = thread_force_on_box(pl, p, v, box);
    const double normal = m * gravity_ + pull.z();  // NED: the floor pushes up by this much
    if (normal < 0.0) {
      pl.contact = BoxContact::airborne;
      continue;
    }
    const Vec3 horizontal_velocity(box.v.x(), box.v.y(), 0.0);
    const double speed = horizontal_velocity.norm();
    if (pl.contact == BoxContact::sliding && speed > 0.0) {
      pl.slide_direction = horizontal_velocity / speed;
      continue;
    }
    // At rest: static friction holds up to mu N.
    const Vec3 horizontal_pull(pull.x(), pull.y(), 0.0);
    const double pull_norm = horizontal_pull.norm();
    if (pull_norm > pl.config.friction_coefficient * normal) {
      pl.contact = BoxContact::sliding;
      pl.slide_direction = horizontal_pull / pull_norm;
    } else {
      pl.contact = BoxContact::stuck;
      box.v.setZero();
    }
  }
}

void DisturbanceSet::default_wind_drag(double c) noexcept {
  for (auto& w : winds_)
    if (w.config.drag_coefficient == 0.0) w.config.drag_coefficient = c;
}

void DisturbanceSet::evaluate(const Vec3& p, const Vec3& v, const Vec3& omega, const Boxes& boxes,
                              DisturbanceWrench& out, Boxes& box_rates) const noexcept {
  out.force.setZero();
  out.torque.setZero();
  for (const auto& h : holds_) {
    if (!h.active) continue;
    Vec3 f = -h.config.stiffness * (p - h.point) - h.config.damping * v;
    const double n = f.norm();
    if (n > h.config.force_limit) f *= h.config.force_limit / n;
    out.force += f;
    out.torque -= h.config.angular_damping * omega;
  }
  for (const auto& w : winds_) {
    out.force += w.config.drag_coefficient * (w.config.mean + w.gust - v);
  }
  for (std::size_t i = 0; i < payloads_.size(); ++i) {
    const PayloadRuntime& pl = payloads_[i];
    const BoxState& box = boxes[i];
    BoxState& rate = box_rates[i];
    const Vec3 pull = thread_force_on_box(pl, p, v, box);
    out.force -= pull;
    const double m = pl.config.mass;
    switch (pl.contact) {
      case BoxContact::stuck:
        rate.p.setZero();
        rate.v.setZero();
        break;
      case BoxContact::sliding: {
        const double normal = std::max(0.0, m * gravity_ + pull.z());
        rate.p = Vec3(box.v.x(), box.v.y(), 0.0);
        rate.v = (Vec3(pull.x(), pull.y(), 0.0) -
                  (pl.config.friction_coefficient * normal) * pl.slide_direction) /
                 m;
        break;
      }
      case BoxContact::airborne:
        rate.p = box.v;
        rate.v = gravity_ * Vec3::UnitZ() + pull / m;
        break;
    }
  }
}

MANREG_AVX_CLONES void DisturbanceSet::end_step(Boxes& boxes) noexcept {
  for (std::size_t i = 0; i < payloads_.size(); ++i) {
    PayloadRuntime& pl = payloads_[i];
    BoxState& box = boxes[i];
    if (pl.contact == BoxContact::sliding) {
      if (box.v.dot(pl.slide_direction) <= 0.0) {  // friction stopped it within the step
        box.v.setZero();
        pl.contact = BoxContact::stuck;
      }
    } else if (pl.contact == BoxContact::airborne && box.p.z() >= pl.floor_z) {
      box.p.z() = pl.floor_z;
      if (box.v.z() < 0.0) continue;  // lifting off, not landing
      box.v.z() = 0.0;                // inelastic landing
      const double speed = Vec3(box.v.x(), box.v.y(), 0.0).norm();
      pl.contact = speed > 0.0 ? BoxContact::sliding : BoxContact::stuck;
      if (speed > 0.0) pl.slide_direction = Vec3(box.v.x(), box.v.y(), 0.0) / speed;
    }
  }
  for (auto& w : winds_) {
    if (w.innovation > 0.0) {
      w.gust = w.ahead[static_cast<std::size_t>(w.next)];
      if (++w.next == kGustBlock) fill_gusts(w);
    }
  }
}

namespace {
// One step's gust: n sub-steps of the OU process from g (left at the last), their mean. The
// sum and the division as the mean of n sub-steps always was: in order, then / n.
template <int kSubsteps>  // 0: n at run time
inline Vec3 step_gust(int n_runtime, double decay, double innovation, NormalRng& rng,
                      Vec3& g) noexcept {
  const int n = kSubsteps > 0 ? kSubsteps : n_runtime;
  for (int a = 0; a < 3; ++a) g[a] = decay * g[a] + innovation * rng.normal();
  if (n == 1) return g;
  Vec3 sum = g;
  for (int j = 1; j < n; ++j) {
    for (int a = 0; a < 3; ++a) g[a] = decay * g[a] + innovation * rng.normal();
    sum += g;
  }
  return sum / static_cast<double>(n);
}

template <int kSubsteps, class Block>
inline void fill_block(Block& ahead, int n, double decay, double innovation, NormalRng& rng,
                       Vec3& g) noexcept {
  for (auto& gust : ahead) gust = step_gust<kSubsteps>(n, decay, innovation, rng, g);
}
}  // namespace

MANREG_AVX_CLONES void DisturbanceSet::fill_gusts(WindRuntime& w) noexcept {
  // Locals: the stores into ahead cannot alias them, so the draws stay in registers.
  NormalRng rng = w.rng;
  Vec3 g = w.last;
  if (w.substeps == 1)
    fill_block<1>(w.ahead, 1, w.decay, w.innovation, rng, g);
  else if (w.substeps == 2)
    fill_block<2>(w.ahead, 2, w.decay, w.innovation, rng, g);
  else
    fill_block<0>(w.ahead, w.substeps, w.decay, w.innovation, rng, g);
  w.rng = rng;
  w.last = g;
  w.next = 0;
}

}  // namespace manreg
