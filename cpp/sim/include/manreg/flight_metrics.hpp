// Many flights in one call, measured while they fly: the metrics `manreg paper` reports
// (python/manreg_core/metrics.py, same definitions and sampling) plus whether and when the
// maneuver finished, without keeping a log. Per sample only t, ||v|| and ||v_ref|| are kept
// (for the cruise ratio, the final window and the median sample weight); the rest is summed.
#pragma once

#include <array>
#include <memory>
#include <optional>
#include <vector>

#include "manreg/controller.hpp"
#include "manreg/disturbance.hpp"
#include "manreg/model.hpp"
#include "manreg/simulator.hpp"
#include "manreg/trajectory.hpp"

namespace manreg {

// Repeated queries along a flight: the segments within reach of the last full search.
// Exact while the query stays within `radius` of `center` (see PathDistance::distance).
struct PathCursor {
  static constexpr int kMaxCandidates = 48;
  Vec3 center = Vec3::Zero();
  double radius2 = -1.0;  // squared; < 0: no candidate set (the next query searches)
  int count = 0;
  int hint = 0;                                          // nearest segment at the last refresh
  Vec3 last = Vec3::Zero();                              // the last query
  std::array<int, kMaxCandidates> segments{};            // in increasing distance from center
  std::array<double, kMaxCandidates> center_distance{};  // of segments[k] from center
};

// Exact Euclidean distance from a point to a polyline, by branch and bound over a tree of
// bounding spheres of vertex ranges, warm-started at the last nearest segment.
class PathDistance {
 public:
  // vertices: m x 3 row-major, m >= 1. Throws std::invalid_argument for m = 0 or non-finite.
  PathDistance(const double* vertices, int count);
  explicit PathDistance(const std::vector<Vec3>& vertices);

  // min over the segments of ||q - segment||; `hint` (in/out) is the segment found last.
  double distance(const Vec3& q, int& hint) const noexcept;
  // The same value, from the cursor's candidates when q is within its radius of its centre.
  // Why exact: with b the distance at the centre c and |q - c| <= rho, d(q) <= b + rho, so
  // every segment as near to q as d(q) is within b + 2 rho of c: the candidates are all the
  // segments within u + 2 rho of c for some u >= b (plus a rounding margin). Otherwise one
  // tree walk gathers them and their minimum; more than kMaxCandidates: a full search, no set.
  // The candidates are scanned nearest to c first and the scan stops at the first whose
  // distance from c, less |q - c|, exceeds the best so far (a lower bound of its distance from
  // q, the distance to a segment being 1-Lipschitz): the same minimum, bit for bit.
  double distance(const Vec3& q, PathCursor& cursor) const noexcept;
  int size() const noexcept { return static_cast<int>(vertices_.size()); }

 private:
  struct Node {
    Vec3 center = Vec3::Zero();
    double radius = 0.0;
    int first = 0, last = 0;    // segments [first, last)
    int left = -1, right = -1;  // children, -1 for a leaf
  };
  int build(int first, int last);
  // Appends to cursor.segments every segment with squared distance <= reach2 from q, the
  // smallest in best2 and its segment in cursor.hint; false when there are more than
  // kMaxCandidates (count and best2 then undefined).
  bool collect(const Vec3& q, double reach2, PathCursor& cursor, double& best2) const noexcept;
  double segment_distance2(const Vec3& q, int i) const noexcept;

  // Segment i: vertex a = vertices_[i], ab to the next, 1 / |ab|^2 (1 for a point).
  struct Segment {
    Vec3 a = Vec3::Zero(), ab = Vec3::Zero();
    double inv_ab2 = 1.0;
  };
  std::vector<Vec3> vertices_;
  std::vector<Segment> segments_;
  std::vector<Node> nodes_;
};

struct FlightMetricsOptions {
  double t_eval = 0.0;               // s, start of the "after release" metrics
  double distance_tolerance = 0.02;  // m, reconverge
  double speed_tolerance = 0.2;      // relative, reconverge
  double speed_floor = 0.02;         // m/s, reconverge
  double final_window = 1.0;         // s, final speeds
  double finish_radius = 0.05;       // m, finish: within it of the end (of the path, periodic)
  int sample_every = 2;              // physics steps per sample (SimLog's log_decimation)
  void validate() const;             // throws std::invalid_argument naming the value
};

// metrics.py's flight_metrics, plus finished / finish_time / final_tau.
struct FlightMetrics {
  double peak_speed = 0.0;
  double max_path_distance = 0.0;
  double mean_path_distance = 0.0;
  double thrust_saturated_time = 0.0;
  double command_saturated_time = 0.0;
  double motor_saturated_time = 0.0;
  double tilt_saturated_time = 0.0;
  bool crashed = false;
  double crash_time = 0.0;  // NaN when not crashed
  CrashReason crash_reason = CrashReason::none;
  double reconverge_time = 0.0;
  double cruise_speed_ratio = 0.0;
  double final_speed = 0.0;
  double final_reference_speed = 0.0;
  double peak_thrust = 0.0;
  double peak_tilt = 0.0;
  double duration = 0.0;
  // Finite maneuver: tau reached its end and the vehicle came within finish_radius of the end
  // point. Periodic (no end; a lap can outlast the flight): from some time after t_eval to
  // the end of the flight the vehicle stayed within finish_radius of its reference point
  // p_d(tau). finish_time: from t_eval to that time (NaN if not finished or crashed).
  bool finished = false;
  double finish_time = 0.0;
  double final_tau = 0.0;
  int samples = 0;
};

// One flight: what Simulator and scenarios.run_scenario take.
struct FlightSpec {
  Trajectory trajectory;
  ControllerConfig controller{};
  SimulatorConfig simulator{};
  std::vector<Disturbance> disturbances{};
  std::optional<VehicleParams> true_vehicle{};
  std::optional<RigidBodyState> initial_state{};  // none: hovering at p_d(0)
  double duration = 20.0;                         // s
  FlightMetricsOptions metrics{};
  std::shared_ptr<const PathDistance> path{};  // the desired path (metrics.sample_path)
  // Optional: a controller built once from (trajectory, controller) for many flights; the
  // flight copies it instead of building its tables. Must match trajectory and controller.
  std::shared_ptr<const Controller> prototype{};
};

// Accumulates one flight's samples (reused across flights: no allocation once sized).
class FlightRecorder {
 public:
  void begin(const FlightMetricsOptions& options, const PathDistance& path, bool periodic,
             double duration_T, const Vec3& end_point, double expected_samples);
  // One sample (a SimLog row): t, p, v, the reference position and velocity, the
  // controller's status bits, motor saturation, total thrust (N), tilt (rad), tau.
  void add(double t, const Vec3& p, const Vec3& v, const Vec3& p_ref, const Vec3& v_ref,
           std::uint32_t status, bool motor_saturated, double thrust, double tilt,
           double tau) noexcept;
  // The same with cos(tilt) (R33, clipped to [-1, 1] here) instead of the tilt: the peak tilt
  // is acos of the smallest (acos decreases), one acos per flight instead of one per sample.
  void add_tilt_cos(double t, const Vec3& p, const Vec3& v, const Vec3& p_ref, const Vec3& v_ref,
                    std::uint32_t status, bool motor_saturated, double thrust, double tilt_cos,
                    double tau) noexcept;
  FlightMetrics finish(bool crashed, double crash_time, CrashReason reason);

 private:
  // Everything but the tilt; true when the sample is after t_eval.
  bool add_common(double t, const Vec3& p, const Vec3& v, const Vec3& p_ref, const Vec3& v_ref,
                  std::uint32_t status, bool motor_saturated, double thrust, double tau) noexcept;

  FlightMetricsOptions options_{};
  const PathDistance* path_ = nullptr;
  bool periodic_ = false;
  double T_ = 0.0;
  Vec3 end_point_ = Vec3::Zero();
  PathCursor cursor_{};
  std::vector<double> t_, speed_, ref_speed_, steps_;  // steps_: finish()'s workspace
  // Running sums and extrema over t >= t_eval, weights from the previous sample's dt.
  double peak_speed_ = 0.0, max_distance_ = 0.0, peak_thrust_ = 0.0, peak_tilt_ = 0.0;
  double min_tilt_cos_ = 2.0;   // of add_tilt_cos samples; 2: none
  double top_ref_speed_ = 0.0;  // the largest reference speed after t_eval
  bool any_after_ = false;
  bool ordered_ = true;                           // t never decreased: the final window is a suffix
  double distance_sum_ = 0.0, weight_sum_ = 0.0;  // all but the last sample after t_eval
  double last_distance_ = 0.0;                    // the last sample's (weight: the median dt)
  bool last_after_ = false;
  int last_flags_ = 0;  // bit 0 command sat, 1 tilt sat, 2 motor sat
  double sat_time_ = 0.0, command_time_ = 0.0, motor_time_ = 0.0, tilt_time_ = 0.0;
  bool last_ok_ = false;
  double reconverge_from_ = 0.0;  // t of the sample after the last bad one after t_eval
  bool bad_pending_ = false;
  bool finished_ = false;
  double finish_at_ = 0.0;
  double last_tau_ = 0.0;
};

// Flies one flight from its spec with `recorder` as workspace.
FlightMetrics fly(const FlightSpec& spec, FlightRecorder& recorder);
// Flies all specs, in order, on `threads` threads (0: the hardware's); results in spec order,
// identical whatever the thread count. Throws std::invalid_argument (naming the flight) for
// a bad spec before any flight starts.
std::vector<FlightMetrics> fly_batch(const std::vector<FlightSpec>& specs, int threads = 1);

}  // namespace manreg
