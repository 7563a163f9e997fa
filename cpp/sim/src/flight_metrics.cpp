#include "manreg/flight_metrics.hpp"
#include "clones.hpp"
#include "require.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <exception>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>

#include <Eigen/Geometry>

namespace manreg {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr int kLeafSegments = 8;
constexpr std::uint32_t kCommandSaturated =
    static_cast<std::uint32_t>(Status::thrust_saturated_high | Status::thrust_saturated_low);
constexpr std::uint32_t kTiltSaturated = static_cast<std::uint32_t>(Status::tilt_saturated);

}  // namespace

// --- PathDistance ------------------------------------------------------------------------

PathDistance::PathDistance(const double* vertices, int count) {
  if (count < 1) detail::fail("PathDistance: the path needs at least one vertex");
  vertices_.resize(static_cast<std::size_t>(count));
  for (int i = 0; i < count; ++i) {
    const Vec3 v(vertices[3 * i], vertices[3 * i + 1], vertices[3 * i + 2]);
    if (!v.allFinite()) detail::fail("PathDistance: vertex ", i, " is not finite");
    vertices_[static_cast<std::size_t>(i)] = v;
  }
  segments_.resize(static_cast<std::size_t>(std::max(count - 1, 0)));
  for (std::size_t i = 0; i + 1 < vertices_.size(); ++i) {
    Segment& g = segments_[i];
    g.a = vertices_[i];
    g.ab = vertices_[i + 1] - g.a;
    const double ab2 = g.ab.dot(g.ab);
    g.inv_ab2 = ab2 > 0.0 ? 1.0 / ab2 : 1.0;
  }
  if (count >= 2) {
    nodes_.reserve(static_cast<std::size_t>(4 * (count / kLeafSegments + 1)));
    build(0, count - 1);
  }
}

PathDistance::PathDistance(const std::vector<Vec3>& vertices)
    : PathDistance(vertices.empty() ? nullptr : vertices[0].data(),
                   static_cast<int>(vertices.size())) {}

int PathDistance::build(int first, int last) {
  const int index = static_cast<int>(nodes_.size());
  nodes_.push_back(Node{});
  Vec3 lo = vertices_[static_cast<std::size_t>(first)], hi = lo;
  for (int i = first; i <= last; ++i) {
    lo = lo.cwiseMin(vertices_[static_cast<std::size_t>(i)]);
    hi = hi.cwiseMax(vertices_[static_cast<std::size_t>(i)]);
  }
  const Vec3 center = 0.5 * (lo + hi);
  double radius = 0.0;
  for (int i = first; i <= last; ++i)
    radius = std::max(radius, (vertices_[static_cast<std::size_t>(i)] - center).norm());
  int left = -1, right = -1;
  if (last - first > kLeafSegments) {
    const int mid = first + (last - first) / 2;
    left = build(first, mid);
    right = build(mid, last);
  }
  // Slightly larger than the farthest vertex: the bound must never cut a true minimum.
  nodes_[static_cast<std::size_t>(index)] =
      Node{center, radius * (1.0 + 1e-12) + 1e-15, first, last, left, right};
  return index;
}

#if defined(__GNUC__)
__attribute__((always_inline))
#endif
inline double
PathDistance::segment_distance2(const Vec3& q, int i) const noexcept {
  // metrics.py's _segment_distance2, s = clip(aq.ab / ab.ab, 0, 1), with the reciprocal.
  const Segment& g = segments_[static_cast<std::size_t>(i)];
  const Vec3 aq = q - g.a;
  const double s = std::min(std::max(aq.dot(g.ab) * g.inv_ab2, 0.0), 1.0);
  const Vec3 diff = aq - s * g.ab;
  return diff.dot(diff);
}

double PathDistance::distance(const Vec3& q, int& hint) const noexcept {
  if (nodes_.empty()) return (q - vertices_[0]).norm();
  const int segments = size() - 1;
  hint = std::min(std::max(hint, 0), segments - 1);
  double best2 = std::numeric_limits<double>::infinity();
  int best_i = hint;
  for (int i = std::max(hint - 2, 0); i <= std::min(hint + 2, segments - 1); ++i) {
    const double d2 = segment_distance2(q, i);
    if (d2 < best2) best2 = d2, best_i = i;
  }
  // Depth-first branch and bound; the tree has depth log2(m / kLeafSegments).
  int stack[64];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Node& n = nodes_[static_cast<std::size_t>(stack[--top])];
    const double lower = std::max((q - n.center).norm() - n.radius, 0.0);
    if (lower * lower > best2) continue;
    if (n.left < 0) {
      for (int i = n.first; i < n.last; ++i) {
        const double d2 = segment_distance2(q, i);
        if (d2 < best2) best2 = d2, best_i = i;
      }
    } else if (top + 2 <= 64) {
      // Nearer child last, so it is searched first.
      const Node& l = nodes_[static_cast<std::size_t>(n.left)];
      const Node& r = nodes_[static_cast<std::size_t>(n.right)];
      const bool left_nearer = (q - l.center).squaredNorm() < (q - r.center).squaredNorm();
      stack[top++] = left_nearer ? n.right : n.left;
      stack[top++] = left_nearer ? n.left : n.right;
    }
  }
  hint = best_i;
  return std::sqrt(best2);
}

MANREG_AVX_CLONES double PathDistance::distance(const Vec3& q, PathCursor& cursor) const noexcept {
  if (nodes_.empty()) return (q - vertices_[0]).norm();
  const Vec3 previous = cursor.last;  // the move's norm only when refreshing
  cursor.last = q;
  const double offset2 = (q - cursor.center).squaredNorm();
  if (cursor.radius2 >= 0.0 && offset2 <= cursor.radius2) {
    // Skipped: center_distance - offset > best (1 + 1e-9) + 1e-12, a margin far above the
    // rounding of either side, so each skipped segment's squared distance exceeds best2.
    const double offset = std::sqrt(offset2);
    double best2 = std::numeric_limits<double>::infinity();
    double bound = best2;
    for (int k = 0; k < cursor.count; ++k) {
      const auto j = static_cast<std::size_t>(k);
      if (cursor.center_distance[j] - offset > bound) break;
      const double d2 = segment_distance2(q, cursor.segments[j]);
      if (d2 < best2) {
        best2 = d2;
        bound = std::sqrt(d2) * (1.0 + 1e-9) + 1e-12;
      }
    }
    return std::sqrt(best2);
  }
  // u >= d(q), so the segments within u + 2 rho hold the nearest one and the new candidates.
  // rho: at least 2 mm and four of the last moves, so a fast flight does not refresh each time.
  const int segments = size() - 1;
  cursor.hint = std::min(std::max(cursor.hint, 0), segments - 1);
  const double u = std::sqrt(segment_distance2(q, cursor.hint));
  const double moved = (q - previous).norm();
  const double rho = std::max({0.125 * u, 2e-3, 4.0 * moved});
  const double reach = (u + 2.0 * rho) * (1.0 + 1e-9) + 1e-12;  // the margin covers rounding
  cursor.center = q;
  cursor.count = 0;
  double best2 = std::numeric_limits<double>::infinity();
  if (collect(q, reach * reach, cursor, best2)) {
    cursor.radius2 = rho * rho * (1.0 - 1e-9);
    // Insertion sort by distance from the centre (at most kMaxCandidates, mostly in order).
    for (int k = 1; k < cursor.count; ++k) {
      const double d = cursor.center_distance[static_cast<std::size_t>(k)];
      const int segment = cursor.segments[static_cast<std::size_t>(k)];
      int i = k;
      for (; i > 0 && cursor.center_distance[static_cast<std::size_t>(i - 1)] > d; --i) {
        cursor.center_distance[static_cast<std::size_t>(i)] =
            cursor.center_distance[static_cast<std::size_t>(i - 1)];
        cursor.segments[static_cast<std::size_t>(i)] =
            cursor.segments[static_cast<std::size_t>(i - 1)];
      }
      cursor.center_distance[static_cast<std::size_t>(i)] = d;
      cursor.segments[static_cast<std::size_t>(i)] = segment;
    }
    return std::sqrt(best2);
  }
  cursor.radius2 = -1.0;
  return distance(q, cursor.hint);
}

MANREG_AVX_CLONES bool PathDistance::collect(const Vec3& q, double reach2, PathCursor& cursor,
                                             double& best2) const noexcept {
  const double reach = std::sqrt(reach2);
  int stack[64];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Node& n = nodes_[static_cast<std::size_t>(stack[--top])];
    if ((q - n.center).norm() - n.radius > reach) continue;
    if (n.left < 0 || top + 2 > 64) {
      for (int i = n.first; i < n.last; ++i) {
        const double d2 = segment_distance2(q, i);
        if (d2 > reach2) continue;
        if (cursor.count == PathCursor::kMaxCandidates) return false;
        cursor.center_distance[static_cast<std::size_t>(cursor.count)] = std::sqrt(d2);
        cursor.segments[static_cast<std::size_t>(cursor.count++)] = i;
        if (d2 < best2) best2 = d2, cursor.hint = i;
      }
    } else {
      stack[top++] = n.left;
      stack[top++] = n.right;
    }
  }
  return true;
}

// --- options -----------------------------------------------------------------------------

void FlightMetricsOptions::validate() const {
  auto check = [](const char* name, double value, bool positive) {
    detail::require(std::isfinite(value) && (positive ? value > 0.0 : value >= 0.0),
                    std::string("FlightMetricsOptions.") + name, value,
                    positive ? "must be finite and > 0" : "must be finite and >= 0");
  };
  if (!std::isfinite(t_eval)) detail::fail("FlightMetricsOptions.t_eval must be finite");
  check("distance_tolerance", distance_tolerance, false);
  check("speed_tolerance", speed_tolerance, false);
  check("speed_floor", speed_floor, false);
  check("final_window", final_window, false);
  check("finish_radius", finish_radius, false);
  detail::require(sample_every >= 1, "FlightMetricsOptions.sample_every", sample_every,
                  "must be >= 1");
}

// --- FlightRecorder ----------------------------------------------------------------------

void FlightRecorder::begin(const FlightMetricsOptions& options, const PathDistance& path,
                           bool periodic, double duration_T, const Vec3& end_point,
                           double expected_samples) {
  options_ = options;
  path_ = &path;
  periodic_ = periodic;
  T_ = duration_T;
  end_point_ = end_point;
  cursor_ = PathCursor{};
  const std::size_t n = static_cast<std::size_t>(std::max(expected_samples, 0.0)) + 2;
  t_.clear();
  speed_.clear();
  ref_speed_.clear();
  t_.reserve(n);
  speed_.reserve(n);
  ref_speed_.reserve(n);
  peak_speed_ = max_distance_ = peak_thrust_ = peak_tilt_ = top_ref_speed_ =
      -std::numeric_limits<double>::infinity();
  ordered_ = true;
  min_tilt_cos_ = 2.0;
  any_after_ = false;
  distance_sum_ = weight_sum_ = 0.0;
  last_distance_ = 0.0;
  last_after_ = false;
  last_flags_ = 0;
  sat_time_ = command_time_ = motor_time_ = tilt_time_ = 0.0;
  last_ok_ = false;
  reconverge_from_ = kNaN;
  bad_pending_ = false;
  finished_ = false;
  finish_at_ = kNaN;
  last_tau_ = 0.0;
}

#if defined(__GNUC__)
__attribute__((always_inline))
#endif
inline bool
FlightRecorder::add_common(double t, const Vec3& p, const Vec3& v, const Vec3& p_ref,
                           const Vec3& v_ref, std::uint32_t status, bool motor_saturated,
                           double thrust, double tau) noexcept {
  if (!t_.empty()) {  // the previous sample's weight is the step to this one
    const double w = t - t_.back();
    ordered_ = ordered_ && t >= t_.back();
    if (last_flags_ & 1) command_time_ += w;
    if (last_flags_ & 2) tilt_time_ += w;
    if (last_flags_ & 4) motor_time_ += w;
    if (last_flags_ & 5) sat_time_ += w;
    if (last_after_) {
      distance_sum_ += last_distance_ * w;
      weight_sum_ += w;
    }
  }
  const double speed = v.norm(), ref_speed = v_ref.norm();
  const double d = path_->distance(p, cursor_);
  const bool after = t >= options_.t_eval;
  t_.push_back(t);  // capacity reserved in begin()
  speed_.push_back(speed);
  ref_speed_.push_back(ref_speed);
  last_flags_ = ((status & kCommandSaturated) ? 1 : 0) | ((status & kTiltSaturated) ? 2 : 0) |
                (motor_saturated ? 4 : 0);
  last_distance_ = d;
  last_after_ = after;
  const double band = std::max(options_.speed_tolerance * ref_speed, options_.speed_floor);
  last_ok_ = d <= options_.distance_tolerance && std::abs(speed - ref_speed) <= band;
  if (after) {
    any_after_ = true;
    peak_speed_ = std::max(peak_speed_, speed);
    top_ref_speed_ = std::max(top_ref_speed_, ref_speed);
    max_distance_ = std::max(max_distance_, d);
    peak_thrust_ = std::max(peak_thrust_, thrust);
    if (!last_ok_) {
      bad_pending_ = true;
    } else if (bad_pending_) {
      reconverge_from_ = t;
      bad_pending_ = false;
    }
    if (periodic_) {  // on the reference from finish_at_ to now
      if ((p - p_ref).norm() > options_.finish_radius) {
        finished_ = false;
      } else if (!finished_) {
        finished_ = true;
        finish_at_ = t;
      }
    } else if (!finished_ && tau >= T_ && (p - end_point_).norm() <= options_.finish_radius) {
      finished_ = true;
      finish_at_ = t;
    }
  }
  last_tau_ = tau;
  return after;
}

void FlightRecorder::add(double t, const Vec3& p, const Vec3& v, const Vec3& p_ref,
                         const Vec3& v_ref, std::uint32_t status, bool motor_saturated,
                         double thrust, double tilt, double tau) noexcept {
  if (add_common(t, p, v, p_ref, v_ref, status, motor_saturated, thrust, tau))
    peak_tilt_ = std::max(peak_tilt_, tilt);
}

MANREG_AVX_CLONES void FlightRecorder::add_tilt_cos(double t, const Vec3& p, const Vec3& v,
                                                    const Vec3& p_ref, const Vec3& v_ref,
                                                    std::uint32_t status, bool motor_saturated,
                                                    double thrust, double tilt_cos,
                                                    double tau) noexcept {
  if (add_common(t, p, v, p_ref, v_ref, status, motor_saturated, thrust, tau))
    min_tilt_cos_ = std::min(min_tilt_cos_, std::min(std::max(tilt_cos, -1.0), 1.0));
}

FlightMetrics FlightRecorder::finish(bool crashed, double crash_time, CrashReason reason) {
  FlightMetrics m;
  const std::size_t n = t_.size();
  m.samples = static_cast<int>(n);
  m.crashed = crashed;
  m.crash_time = crashed ? crash_time : kNaN;
  m.crash_reason = crashed ? reason : CrashReason::none;
  m.final_tau = last_tau_;
  if (n == 0) return m;
  // The last sample weighs the median step (metrics.sample_weights).
  double w_last = 0.0;
  if (n >= 2) {
    std::vector<double>& steps = steps_;
    steps.resize(n - 1);
    for (std::size_t i = 0; i + 1 < n; ++i) steps[i] = t_[i + 1] - t_[i];
    const std::size_t k = steps.size() / 2;
    std::nth_element(steps.begin(), steps.begin() + static_cast<long>(k), steps.end());
    w_last = steps[k];
    if (steps.size() % 2 == 0) {
      const double lower = *std::max_element(steps.begin(), steps.begin() + static_cast<long>(k));
      w_last = 0.5 * (lower + w_last);
    }
  }
  m.command_saturated_time = command_time_ + ((last_flags_ & 1) ? w_last : 0.0);
  m.tilt_saturated_time = tilt_time_ + ((last_flags_ & 2) ? w_last : 0.0);
  m.motor_saturated_time = motor_time_ + ((last_flags_ & 4) ? w_last : 0.0);
  m.thrust_saturated_time = sat_time_ + ((last_flags_ & 5) ? w_last : 0.0);
  const double distance_sum = distance_sum_ + (last_after_ ? last_distance_ * w_last : 0.0);
  const double weight_sum = weight_sum_ + (last_after_ ? w_last : 0.0);
  m.mean_path_distance = weight_sum > 0.0 ? distance_sum / weight_sum : kNaN;
  m.peak_speed = any_after_ ? peak_speed_ : kNaN;
  m.max_path_distance = any_after_ ? max_distance_ : kNaN;
  m.peak_thrust = any_after_ ? peak_thrust_ : kNaN;
  const double tilt =
      min_tilt_cos_ <= 1.0 ? std::max(peak_tilt_, std::acos(min_tilt_cos_)) : peak_tilt_;
  m.peak_tilt = any_after_ ? tilt : kNaN;
  if (crashed || !any_after_ || !last_ok_) {
    m.reconverge_time = kNaN;
  } else {
    m.reconverge_time =
        std::isnan(reconverge_from_) && !bad_pending_ ? 0.0 : reconverge_from_ - options_.t_eval;
  }
  // Cruise: after t_eval where the reference speed is at least 90 % of its largest value.
  // (top: the running maximum add_common kept, over the same samples in the same order.)
  const double top = any_after_ ? top_ref_speed_ : std::numeric_limits<double>::infinity();
  double ratio_sum = 0.0;
  int cruise = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (t_[i] >= options_.t_eval && ref_speed_[i] >= 0.9 * top && ref_speed_[i] > 0.0) {
      ratio_sum += speed_[i] / ref_speed_[i];
      ++cruise;
    }
  }
  m.cruise_speed_ratio = cruise > 0 ? ratio_sum / cruise : kNaN;
  if (crashed) {
    m.final_speed = m.final_reference_speed = kNaN;
  } else {
    double s = 0.0, r = 0.0;
    int count = 0;
    // In time order the window is a suffix: start where it starts (the same sums).
    std::size_t first = 0;
    if (ordered_) {
      first = n - 1;
      while (first > 0 && t_[first - 1] >= t_[n - 1] - options_.final_window) --first;
    }
    for (std::size_t i = first; i < n; ++i) {
      if (t_[i] >= t_[n - 1] - options_.final_window) {
        s += speed_[i];
        r += ref_speed_[i];
        ++count;
      }
    }
    m.final_speed = s / count;
    m.final_reference_speed = r / count;
  }
  m.duration = t_[n - 1] - t_[0];
  m.finished = finished_ && !crashed;
  m.finish_time = m.finished ? finish_at_ - options_.t_eval : kNaN;
  return m;
}

// --- flying ------------------------------------------------------------------------------

namespace {

void check_spec(const FlightSpec& spec, std::size_t index) {
  try {
    if (!spec.path) detail::fail("path: missing (a PathDistance of the desired path)");
    detail::require(std::isfinite(spec.duration) && spec.duration > 0.0 && spec.duration <= 1e6,
                    "duration", spec.duration, "must be finite, > 0 and <= 1e6 s");
    spec.controller.validate();
    spec.simulator.validate();
    spec.metrics.validate();
  } catch (const std::invalid_argument& e) {
    detail::fail("flight ", index, ": ", e.what());
  }
}

// R33 of the body's unit quaternion (normalized after every step), without the rest of R.
double tilt_cos_of(const Vec4& q) noexcept { return 1.0 - 2.0 * (q[1] * q[1] + q[2] * q[2]); }

}  // namespace

MANREG_AVX_CLONES FlightMetrics fly(const FlightSpec& spec, FlightRecorder& recorder) {
  check_spec(spec, 0);
  Simulator sim = spec.prototype ? Simulator(Controller(*spec.prototype), spec.simulator,
                                             spec.disturbances, spec.true_vehicle)
                                 : Simulator(spec.trajectory, spec.controller, spec.simulator,
                                             spec.disturbances, spec.true_vehicle);
  if (spec.initial_state) sim.reset(*spec.initial_state);
  const Trajectory& trajectory = sim.controller().trajectory();
  const long steps = std::lround(spec.duration * spec.simulator.physics_rate);
  const int every = spec.metrics.sample_every;
  recorder.begin(spec.metrics, *spec.path, trajectory.periodic(), trajectory.duration(),
                 trajectory.state(trajectory.duration()).head<3>(),
                 static_cast<double>(steps) / every + 1.0);
  const ControlOutput& control = sim.control_output();
  const RigidBody::State& body = sim.body_state();
  long countdown = 0;  // steps to the next sample
  for (long i = 0; i < steps; ++i) {
    const bool sample = countdown == 0;       // SimLog rows: the state before the step, the
    Vec3 p = Vec3::Zero(), v = Vec3::Zero();  // command and forces applied over it
    double t = 0.0, tilt_cos = 1.0;
    if (sample) {
      p = body.p;
      v = body.v;
      tilt_cos = tilt_cos_of(body.q);
      t = sim.time();
      countdown = every;
    }
    --countdown;
    const bool was_crashed = sim.crashed();
    if (!sim.step()) break;
    if (sample)
      recorder.add_tilt_cos(t, p, v, control.z_ref.segment<3>(zi::p),
                            control.z_ref.segment<3>(zi::v),
                            static_cast<std::uint32_t>(control.status), sim.motor_saturated(),
                            sim.motor_forces().sum(), tilt_cos, control.tau);
    if (!was_crashed && sim.crashed()) {  // SimLog's extra row where the crash was detected
      recorder.add_tilt_cos(sim.time(), body.p, body.v, control.z_ref.segment<3>(zi::p),
                            control.z_ref.segment<3>(zi::v),
                            static_cast<std::uint32_t>(control.status), sim.motor_saturated(),
                            sim.motor_forces().sum(), tilt_cos_of(body.q), control.tau);
    }
  }
  return recorder.finish(sim.crashed(), sim.crash_time(), sim.crash_reason());
}

std::vector<FlightMetrics> fly_batch(const std::vector<FlightSpec>& specs, int threads) {
  for (std::size_t i = 0; i < specs.size(); ++i) check_spec(specs[i], i);
  std::vector<FlightMetrics> out(specs.size());
  if (threads <= 0) threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  threads = static_cast<int>(std::min<std::size_t>(static_cast<std::size_t>(threads),
                                                   std::max<std::size_t>(specs.size(), 1)));
  std::atomic<std::size_t> next{0};
  std::exception_ptr error;
  std::atomic<bool> failed{false};
  auto worker = [&](std::exception_ptr* slot) {
    FlightRecorder recorder;
    try {
      for (std::size_t i = next++; i < specs.size() && !failed; i = next++)
        out[i] = fly(specs[i], recorder);
    } catch (...) {
      *slot = std::current_exception();
      failed = true;
    }
  };
  if (threads == 1) {
    worker(&error);
  } else {
    std::vector<std::exception_ptr> errors(static_cast<std::size_t>(threads));
    std::vector<std::thread> pool;
    for (int k = 0; k < threads; ++k)
      pool.emplace_back(worker, &errors[static_cast<std::size_t>(k)]);
    for (auto& th : pool) th.join();
    for (auto& e : errors)
      if (e && !error) error = e;
  }
  if (error) std::rethrow_exception(error);
  return out;
}

}  // namespace manreg
