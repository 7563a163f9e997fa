// The float controller flies the paper's scenarios in the double simulator: each scenario and
// time source once with the double Controller (the simulator's own) and once with the float
// one (float_adapter, behind Simulator::set_outer_controller), the same flight metrics
// (flight_metrics.hpp, as `manreg paper` samples them) compared within the tolerances below.
// Prints a table; exits 1 on any violation.
//   float_in_sim
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "figure8_table.h"  // generated: figure8, figure8_rows (the Crazyswarm2 figure8)
#include "float_adapter.hpp"
#include "manreg/disturbance.hpp"
#include "manreg/flight_metrics.hpp"
#include "manreg/simulator.hpp"

using namespace manreg;

namespace {

// The float controller as the simulator's outer loop: z and t narrowed to float inside the
// adapter, its outputs widened (exactly) into the ControlOutput fields the simulator reads.
class FloatOuter final : public OuterController {
 public:
  explicit FloatOuter(std::unique_ptr<float_adapter::FloatController> c) : c_(std::move(c)) {}
  void reset(double t) noexcept override { c_->reset(t); }
  Status step(double t, const Vec7& z, ControlOutput& out) noexcept override {
    double zd[7];
    for (int i = 0; i < 7; ++i) zd[i] = z[i];
    float_adapter::StepOutput o;
    c_->step(t, zd, o);
    out.command = AttitudeCommand{o.thrust, o.roll, o.pitch, o.yaw_rate};
    out.tau = out.projection.tau = o.tau;
    for (int i = 0; i < 7; ++i) out.z_ref[i] = o.z_ref[i];
    out.yaw_setpoint = o.z_ref[zi::psi];
    out.lyapunov = o.lyapunov;
    out.projection.status = static_cast<ProjectionStatus>(o.projection_status);
    out.status = static_cast<Status>(o.status);
    return out.status;
  }

 private:
  std::unique_ptr<float_adapter::FloatController> c_;
};

struct Scenario {
  std::string name;
  Trajectory trajectory;  // double, for the simulator, its own controller and the path
  // The same maneuver in float.
  std::unique_ptr<float_adapter::FloatController> (*make_float)(const float_adapter::Options&,
                                                                std::string&);
  std::vector<Disturbance> disturbances;
  double controller_start = 1.0, t_eval = 1.0, duration = 0.0, max_thrust = 0.0;
  std::optional<RigidBodyState> initial{};  // none: hovering at p_d(0)
};

// scenarios.py's _circle_trajectory and _CIRCLE_PARAMS: from [0.25, 0, -1] m, r 0.25 m,
// 0.1 m/s, direction +1.
const double kCircleCenter[3] = {0.0, 0.0, -1.0};
// _TURN_PARAMS, and _turn_trajectory's turn without its speed-up piece.
const double kTurnSpeed = 0.2, kTurnHeading = kPi, kTurnAngle = kPi / 2, kTurnLegIn = 0.6,
             kTurnLegOut = 0.6, kTurnCorner = 0.15, kTurnRamp = 0.5;
const Vec3 kTurnStartP(0.5, 0.0, -1.0);
Vec3 turn_origin() {
  const Vec3 d1(std::cos(kTurnHeading), std::sin(kTurnHeading), 0.0);
  return kTurnStartP - 0.5 * kTurnSpeed * kTurnRamp * d1;
}
double turn_leg_in() { return kTurnLegIn + 0.5 * kTurnSpeed * kTurnRamp; }

std::unique_ptr<float_adapter::FloatController> float_circle(const float_adapter::Options& o,
                                                             std::string& error) {
  return float_adapter::FloatController::circle(kCircleCenter, 0.25, 0.1, 1, o, error);
}
std::unique_ptr<float_adapter::FloatController> float_turn(const float_adapter::Options& o,
                                                           std::string& error) {
  const Vec3 p0 = turn_origin();
  const double start[3] = {p0[0], p0[1], p0[2]};
  return float_adapter::FloatController::turn(start, kTurnHeading, kTurnAngle, kTurnSpeed,
                                              turn_leg_in(), kTurnLegOut, kTurnCorner, kTurnRamp,
                                              kTurnRamp, o, error);
}

// _FIGURE8_PARAMS: the file 1 m up.
const double kFigure8Offset[3] = {0.0, 0.0, -1.0};
std::unique_ptr<float_adapter::FloatController> float_figure8(const float_adapter::Options& o,
                                                              std::string& error) {
  return float_adapter::FloatController::crazyswarm(figure8, figure8_rows, kFigure8Offset, o,
                                                    error);
}

std::vector<Scenario> scenarios() {
  std::vector<Scenario> out;
  const Trajectory circle = Trajectory::circle(
      Vec3(kCircleCenter[0], kCircleCenter[1], kCircleCenter[2]), 0.25, 0.1, 0.0, 0.0, 1);
  {  // _build_hold_circle: hover 1 s, Hold(0, 1 + 5 s), 10 s after the release, 0.31 N cap
    Hold hold;
    hold.start = 0.0;
    hold.end = 6.0;
    out.push_back({"hold-circle", circle, float_circle, {hold}, 1.0, 6.0, 16.0, 0.31});
  }
  // _build_circle: one lap after the 1 s hover.
  out.push_back({"circle", circle, float_circle, {}, 1.0, 1.0, 1.0 + circle.duration(), 0.0});
  {  // _build_turn: the turn from [0.5, 0, -1] at 0.2 m/s, then 3 s settling.
    const Trajectory turn = Trajectory::turn(turn_origin(), kTurnHeading, kTurnAngle, kTurnSpeed,
                                             turn_leg_in(), kTurnLegOut, kTurnCorner, kTurnRamp)
                                .starting_at(kTurnRamp);
    const double duration = 1.0 + turn.duration() + 3.0;
    out.push_back({"turn", turn, float_turn, {}, 1.0, 1.0, duration, 0.0});
    // _build_payload_turn: the same dragging a 5 g box on a 1.05 m thread, friction 0.4.
    Payload box;
    box.mass = 0.005;
    box.friction_coefficient = 0.4;
    box.thread_length = 1.05;
    out.push_back({"payload-turn", turn, float_turn, {box}, 1.0, 1.0, duration, 0.0});
  }
  {  // _build_figure8: on the reference at t = 0 (by flatness), no hover, a 1 m/s breeze with
     // 0.3 m/s gusts (seed 1; without rotor drag and a drag coefficient it pushes nothing), the
     // file's 7.3 s and 2 s settling.
    const Trajectory f8 = Trajectory::from_crazyswarm_rows(
        figure8, figure8_rows, Vec3(kFigure8Offset[0], kFigure8Offset[1], kFigure8Offset[2]));
    Wind wind;
    wind.mean = Vec3(1.0, 0.0, 0.0);
    wind.gust_intensity = 0.3;
    wind.seed = 1;
    Scenario s{"figure8", f8, float_figure8, {wind}, 0.0, 0.0, f8.duration() + 2.0, 0.0};
    s.initial = f8.rigid_body_state(VehicleParams{}, 0.0);
    out.push_back(std::move(s));
  }
  return out;
}

// The desired path as a polyline: one lap or the whole maneuver, 4000 points in tau
// (finer than metrics.sample_path's 5 mm; the same path for both scalars).
std::shared_ptr<const PathDistance> path_of(const Trajectory& trajectory) {
  const int n = 4000;
  std::vector<Vec3> vertices;
  for (int k = 0; k < n; ++k)
    vertices.push_back(trajectory.state(trajectory.duration() * k / (n - 1)).head<3>());
  return std::make_shared<const PathDistance>(vertices);
}

struct Flight {
  FlightMetrics metrics;
  std::vector<Vec3> positions;  // at the samples
};

// flight_metrics.cpp's fly(), with an optional outer controller.
Flight fly(const Scenario& s, const ControllerConfig& cc, OuterController* outer,
           const PathDistance& path) {
  SimulatorConfig config;  // PAPER_SETUP: no rotor drag; 1 kHz physics, samples at 500 Hz
  config.rotor_drag = false;
  config.physics_rate = 1000.0;
  config.controller_start = s.controller_start;
  Simulator sim(s.trajectory, cc, config, s.disturbances);
  sim.set_outer_controller(outer);
  if (s.initial)
    sim.reset(*s.initial);
  else
    sim.reset();
  FlightMetricsOptions options;
  options.t_eval = s.t_eval;
  options.sample_every = 2;
  const long steps = std::lround(s.duration * config.physics_rate);
  const Trajectory& tr = s.trajectory;
  FlightRecorder recorder;
  recorder.begin(options, path, tr.periodic(), tr.duration(), tr.state(tr.duration()).head<3>(),
                 static_cast<double>(steps) / options.sample_every + 1.0);
  Flight flight;
  const ControlOutput& control = sim.control_output();
  const RigidBody::State& body = sim.body_state();
  auto tilt_cos = [&] { return 1.0 - 2.0 * (body.q[1] * body.q[1] + body.q[2] * body.q[2]); };
  for (long i = 0; i < steps; ++i) {
    const bool sample = i % options.sample_every == 0;
    const Vec3 p = body.p, v = body.v;
    const double t = sim.time(), c = tilt_cos();
    if (!sim.step()) break;
    if (sample) {
      recorder.add_tilt_cos(t, p, v, control.z_ref.segment<3>(zi::p),
                            control.z_ref.segment<3>(zi::v),
                            static_cast<std::uint32_t>(control.status), sim.motor_saturated(),
                            sim.motor_forces().sum(), c, control.tau);
      flight.positions.push_back(p);
    }
  }
  flight.metrics = recorder.finish(sim.crashed(), sim.crash_time(), sim.crash_reason());
  return flight;
}

// A metric and its tolerance: |float - double| <= max(absolute, relative |double|), or both
// NaN (a flight that never reconverges). Peak speed, path distances, cruise speed ratio, peak
// thrust and tilt: 0.5 % or 0.1 mm (0.1 mm/s, 0.1 mN, 0.1 mrad); times: 0.05 s (five control
// periods: a threshold crossing moves by whole samples), the final tau 0.2 s (after an arrival tau
// runs with the clock: the arrival's step carries over). Measured: see embedded/README.md (Float in
// the simulator).
struct Check {
  const char* name;
  double FlightMetrics::*field;
  double absolute, relative;
};
const Check kChecks[] = {
    {"peak_speed", &FlightMetrics::peak_speed, 1e-4, 5e-3},
    {"max_path_distance", &FlightMetrics::max_path_distance, 1e-4, 5e-3},
    {"mean_path_distance", &FlightMetrics::mean_path_distance, 1e-4, 5e-3},
    {"thrust_saturated_time", &FlightMetrics::thrust_saturated_time, 0.05, 0.0},
    {"reconverge_time", &FlightMetrics::reconverge_time, 0.05, 0.0},
    {"cruise_speed_ratio", &FlightMetrics::cruise_speed_ratio, 1e-4, 5e-3},
    {"peak_thrust", &FlightMetrics::peak_thrust, 1e-4, 5e-3},
    {"peak_tilt", &FlightMetrics::peak_tilt, 1e-4, 5e-3},
    {"final_tau", &FlightMetrics::final_tau, 0.2, 0.0},
};
// m, the largest distance between the float and the double flight at one sample.
constexpr double kPositionGap = 1e-2;

}  // namespace

int main() {
  int violations = 0;
  std::printf("%-12s %-10s %-22s %12s %12s %10s %10s\n", "scenario", "time", "metric", "double",
              "float", "|diff|", "tolerance");
  for (const Scenario& s : scenarios()) {
    const std::shared_ptr<const PathDistance> path = path_of(s.trajectory);
    for (bool projection : {false, true}) {
      const char* source = projection ? "projection" : "clock";
      ControllerConfig cc;  // run_scenario: the default vehicle and gains
      cc.time_source = projection ? TimeSource::projection : TimeSource::clock;
      cc.disturbance_rejection = DisturbanceRejection::paper;
      cc.max_thrust = s.max_thrust;
      float_adapter::Options options;
      options.projection_time = projection;
      options.paper_rejection = true;
      options.max_thrust = s.max_thrust;
      std::string error;
      auto float_controller = s.make_float(options, error);
      if (!float_controller) {
        std::printf("%s %s: the float controller: %s\n", s.name.c_str(), source, error.c_str());
        return 1;
      }
      FloatOuter outer(std::move(float_controller));
      const Flight d = fly(s, cc, nullptr, *path);
      const Flight f = fly(s, cc, &outer, *path);
      for (const Check& c : kChecks) {
        const double a = d.metrics.*c.field, b = f.metrics.*c.field;
        const double diff = std::abs(a - b);
        const double tol = std::max(c.absolute, c.relative * std::abs(a));
        const bool bad = !(diff <= tol) && !(std::isnan(a) && std::isnan(b));
        violations += bad;
        std::printf("%-12s %-10s %-22s %12.6g %12.6g %10.3g %10.3g%s\n", s.name.c_str(), source,
                    c.name, a, b, diff, tol, bad ? "  VIOLATION" : "");
      }
      // The same outcome: no crash, and finished (or not) alike.
      const bool outcome_bad =
          d.metrics.crashed || f.metrics.crashed || d.metrics.finished != f.metrics.finished;
      violations += outcome_bad;
      double gap = 0.0;  // largest distance between the two flights at the same sample
      const std::size_t n = std::min(d.positions.size(), f.positions.size());
      for (std::size_t k = 0; k < n; ++k)
        gap = std::max(gap, (d.positions[k] - f.positions[k]).norm());
      const bool gap_bad = !(gap <= kPositionGap) || d.positions.size() != f.positions.size();
      violations += gap_bad;
      std::printf("%-12s %-10s %-22s %12s %12s %10.3g %10.3g%s\n", s.name.c_str(), source,
                  "position_gap", "", "", gap, kPositionGap, gap_bad ? "  VIOLATION" : "");
      auto outcome = [](const FlightMetrics& m) {
        return m.crashed ? "crashed" : (m.finished ? "finished" : "flying");
      };
      std::printf("%-12s %-10s %-22s %12s %12s%s\n", s.name.c_str(), source, "outcome",
                  outcome(d.metrics), outcome(f.metrics), outcome_bad ? "  VIOLATION" : "");
    }
  }
  std::printf("float_in_sim: %d violations\n", violations);
  return violations == 0 ? 0 : 1;
}
