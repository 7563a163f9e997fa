// Disturbances for the simulator: each kind is a plain, validated parameter struct; a run
// takes any list of them (several of a kind allowed). DisturbanceSet is their composition:
// built once, it keeps one vector per kind and their run-time state, so a physics step
// iterates plain arrays (no virtual call, no allocation).
#pragma once

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <variant>
#include <vector>

#include "manreg/types.hpp"
#include "manreg/vehicle.hpp"

namespace manreg {

// A stiff hand: a spring-damper pulls the vehicle toward `point` and damps its velocity,
// the total force limited to `force_limit` (a hand is not infinitely strong), and a
// damper brakes the attitude rate. Active for start <= t < end, then released at once.
// Defaults: 20 N/m keeps a Crazyflie whose controller pushes with the ~0.25 N it can produce
// sideways within about 1 cm; damping 1.5 N s/m is about critical for 29 g; the angular
// damper (time constant I / c ~ 80 ms) slows the body's rotation without pinning it, so
// the angles still follow the commands as in the paper's experiment.
struct Hold {
  double start = 0.0;             // s
  double end = 5.0;               // s, may be +inf (never released)
  std::optional<Vec3> point{};    // NED m; none: the vehicle's position when the hold starts
  double stiffness = 20.0;        // N/m
  double damping = 1.5;           // N s/m, on the vehicle velocity
  double angular_damping = 2e-4;  // N m s, on the body rate
  double force_limit = 1.0;       // N, bound on |spring + damper force|

  void validate() const;  // throws std::invalid_argument naming the field
};

// A box on the floor dragged through a thread tied to the vehicle's centre of mass. The
// thread is inextensible when taut (a stiff unilateral spring-damper, tension >= 0) and
// exerts nothing when slack. The box: a point mass with Coulomb friction on the floor
// (sticks while the horizontal pull is within mu N, slides against kinetic friction mu N
// otherwise, N = m g minus the thread's lift), leaves the floor when the thread lifts more
// than its weight, lands inelastically.
struct Payload {
  double mass = 0.005;                 // kg
  double friction_coefficient = 0.5;   // mu, static and kinetic
  double thread_length = 1.2;          // m; > the hover altitude, so the box starts on the floor
  std::optional<Vec3> box_position{};  // NED m; none: on the floor right below the vehicle at reset
  double floor_altitude = 0.0;         // m, the box's floor (altitude, = -z)
  double thread_stiffness = 500.0;     // N/m when taut (0.1 mm stretch per 0.05 N)
  double thread_damping_ratio = 0.5;   // of the taut thread's box-vehicle mode

  void validate() const;
};

// Wind: air velocity = mean + gusts; force on the vehicle = drag_coefficient (air velocity -
// vehicle velocity), linear drag. Gusts per axis are the first-order (exponentially
// correlated) Dryden form: an Ornstein-Uhlenbeck process with standard deviation
// gust_intensity and correlation time length_scale / V, V = max(|mean|, 1 m/s), discretized
// exactly on a grid of at most 1 ms, seeded. V does not depend on the vehicle, so every
// controller meets the same gust history for a given seed. A physics step longer than 1 ms is
// split into n equal sub-steps of the grid (n = ceil(dt / 1 ms), at most kMaxGustSubsteps) and
// the gust over the step is their mean: at 500 Hz the gust path is the 1 kHz one, bit for bit,
// and each step's gust impulse is that of the two 1 kHz steps it spans.
// The air velocity also enters the simulator's rotor drag (SimulatorConfig.rotor_drag, on by
// default), which is the Crazyflie's main aerodynamic force; drag_coefficient is an
// isotropic drag on top of it (0 by default, as rotorpy's parasitic c_D). Without rotor drag,
// Foerster 2015's rotor-drag coefficient 9.2e-7 kg/rad times the four rotors' hover speed
// (~8400 rad/s in total), 7.7e-3 N s/m, is the value that models the same force.
// Without rotor drag a wind must still act: the simulator then gives every Wind whose
// drag_coefficient is 0 this isotropic drag (DisturbanceSet::default_wind_drag).
inline constexpr double kIsotropicWindDrag = 7.7e-3;  // N s/m

struct Wind {
  Vec3 mean = Vec3::Zero();     // m/s, NED
  double gust_intensity = 0.0;  // m/s, std per axis
  double length_scale = 1.0;    // m
  std::uint64_t seed = 0;
  double drag_coefficient = 0.0;  // N s/m, on top of the rotor drag

  void validate() const;
};

// The true vehicle differs from the one the controllers know: its mass is mass_scale times
// (same inertia), every motor gives thrust_scale times the force asked (battery), and the
// attitude measured (by the onboard loop and in the outer loop's yaw) is the true roll,
// pitch, yaw plus attitude_bias. Several combine: scales multiply, biases add.
struct ModelMismatch {
  double mass_scale = 1.0;
  double thrust_scale = 1.0;
  Vec3 attitude_bias = Vec3::Zero();  // rad, [roll, pitch, yaw]

  void validate() const;
};

using Disturbance = std::variant<Hold, Payload, Wind, ModelMismatch>;

// Counter-based splitmix64 stream with ziggurat normals (256 layers: one 64-bit draw, a
// multiply and a compare for about 99 % of the normals; no log, sine or cosine): portable
// (bit-identical across standard libraries, unlike std::normal_distribution, given the same
// exp, log and erfc for the table), tiny, allocation-free.
class NormalRng {
 public:
  static constexpr int kZigguratLayers = 256;
  static constexpr double kZigguratR = 3.6541528853610088;  // x[1]: where the tail starts
  struct Ziggurat {
    double area = 0.0;                            // v: of each strip, under f = exp(-x^2 / 2)
    std::array<double, kZigguratLayers + 1> x;    // strip i spans [0, x[i]]; x[N] = 0
    std::array<double, kZigguratLayers + 1> f;    // f(x[i]); f[N] = 1
    std::array<double, kZigguratLayers + 1> x_u;  // x[i] 2^-52 (exact): u x[i] in one product
  };
  static const Ziggurat& ziggurat() noexcept;  // built once, on first use

  explicit NormalRng(std::uint64_t seed = 0) noexcept : table_(&ziggurat()) { reseed(seed); }
  void reseed(std::uint64_t seed) noexcept { state_ = seed; }
  std::uint64_t next_u64() noexcept {
    std::uint64_t z = (state_ += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  double uniform() noexcept {  // in (0, 1)
    return (static_cast<double>(next_u64() >> 11) + 0.5) * 0x1.0p-53;
  }
  double normal() noexcept {  // standard normal; inline: the strips' interiors
    const std::uint64_t bits = next_u64();
    const auto i = static_cast<std::size_t>(bits & (kZigguratLayers - 1));
    // The top 53 bits as a signed integer: u in (-1, 1), symmetric, independent of i.
    // u = n 2^-52, so u x[i] = n x_u[i] exactly (scaling by 2^-52 is exact).
    const double n = static_cast<double>(static_cast<std::int64_t>(bits) >> 11) + 0.5;
    const double x = n * table_->x_u[i];
    if (std::abs(x) < table_->x[i + 1]) return x;
    return normal_edge(static_cast<int>(i), n * 0x1.0p-52, x);
  }

 private:
  // The tail (strip 0) or a wedge: returns a normal (drawing again after a rejection).
  double normal_edge(int strip, double u, double x) noexcept;

  const Ziggurat* table_;
  std::uint64_t state_ = 0;
};

// The point-mass box of a Payload: part of the simulator's RK4 state.
struct BoxState {
  Vec3 p = Vec3::Zero();
  Vec3 v = Vec3::Zero();
};

enum class BoxContact : std::uint8_t { stuck, sliding, airborne };

// Force (NED) and torque (body) on the vehicle from every disturbance.
struct DisturbanceWrench {
  Vec3 force = Vec3::Zero();
  Vec3 torque = Vec3::Zero();
};

class DisturbanceSet {
 public:
  static constexpr int kMaxPayloads = 4;
  using Boxes = std::array<BoxState, kMaxPayloads>;

  DisturbanceSet() = default;
  // Validates every entry (std::invalid_argument naming the kind, index and field) and checks
  // that the stiff ones are resolved by the physics step dt (RK4 needs |lambda| dt <= 1 for
  // the hold's and the thread's spring-damper modes). `vehicle` is the true vehicle before
  // any ModelMismatch.
  DisturbanceSet(const std::vector<Disturbance>& list, const VehicleParams& vehicle, double dt);

  // Combined model mismatch.
  double mass_scale() const noexcept { return mass_scale_; }
  double thrust_scale() const noexcept { return thrust_scale_; }
  const Vec3& attitude_bias() const noexcept { return attitude_bias_; }

  int hold_count() const noexcept { return static_cast<int>(holds_.size()); }
  int payload_count() const noexcept { return static_cast<int>(payloads_.size()); }
  int wind_count() const noexcept { return static_cast<int>(winds_.size()); }

  // Restarts the run-time state: boxes at their initial place (throws std::invalid_argument
  // when a thread would start stretched or a box below its floor), winds reseeded with their
  // gusts drawn from the stationary distribution, holds forget their captured point. A throw
  // changes nothing.
  void reset(const Vec3& vehicle_position, Boxes& boxes);
  // Gives every wind whose drag_coefficient is 0 the coefficient c (a model without rotor drag).
  void default_wind_drag(double c) noexcept;

  // At the start of the step [t, t + dt]: holds switch on or off (and capture their point),
  // each box chooses stick / slide / flight from the forces now. Allocation-free.
  void begin_step(double t, const Vec3& p, const Vec3& v, Boxes& boxes) noexcept;
  // Wrench on the vehicle and the boxes' derivatives at one RK4 stage (modes and the air
  // velocity held over the step). `box_rates[i]` receives (p', v') of box i.
  void evaluate(const Vec3& p, const Vec3& v, const Vec3& omega, const Boxes& boxes,
                DisturbanceWrench& out, Boxes& box_rates) const noexcept;
  // After the step: a sliding box whose velocity friction reversed sticks, a box in flight
  // that reached its floor lands; the gusts advance by dt.
  void end_step(Boxes& boxes) noexcept;

  // Diagnostics for the log (valid after begin_step).
  double thread_tension(int payload, const Vec3& p, const Vec3& v,
                        const Boxes& boxes) const noexcept;
  BoxContact box_contact(int payload) const noexcept { return payloads_[payload].contact; }
  Vec3 air_velocity(int wind) const noexcept {
    return winds_[wind].config.mean + winds_[wind].gust;
  }
  bool hold_active(int hold) const noexcept { return holds_[hold].active; }
  bool any_hold_active() const noexcept {
    for (const auto& h : holds_)
      if (h.active) return true;
    return false;
  }
  // evaluate()'s force when no hold is active and there is no payload (its torque is then 0):
  // the winds' drag, the same sum in the same order. Inline: the physics step's hot path.
  void add_wind_force(const Vec3& v, Vec3& force) const noexcept {
    for (const auto& w : winds_) force += w.config.drag_coefficient * (w.config.mean + w.gust - v);
  }
  // The same force as push - drag v, linear in v: push = sum c (mean + gust), drag = sum c
  // (the gusts are constant over a physics step, so a step computes them once for its stages).
  void wind_force_terms(Vec3& push, double& drag) const noexcept {
    push.setZero();
    drag = 0.0;
    for (const auto& w : winds_) {
      push += w.config.drag_coefficient * (w.config.mean + w.gust);
      drag += w.config.drag_coefficient;
    }
  }

 private:
  struct HoldRuntime {
    Hold config;
    Vec3 point = Vec3::Zero();
    bool captured = false;
    bool active = false;
  };
  struct PayloadRuntime {
    Payload config;
    double damping = 0.0;  // N s/m of the taut thread
    double floor_z = 0.0;  // NED z of the floor
    BoxContact contact = BoxContact::stuck;
    Vec3 slide_direction = Vec3::Zero();  // horizontal unit vector while sliding
  };
  static constexpr int kMaxGustSubsteps = 16;
  // The gusts do not depend on the flight: they are drawn kGustBlock steps ahead, in one
  // tight loop, in the order the steps would draw them.
  static constexpr int kGustBlock = 32;
  struct WindRuntime {
    Wind config;
    double decay = 0.0;       // exp(-h / correlation time), h = dt / substeps
    double innovation = 0.0;  // gust_intensity sqrt(1 - decay^2)
    int substeps = 1;
    Vec3 last = Vec3::Zero();  // the gust at the last sub-step drawn
    Vec3 gust = Vec3::Zero();  // what acts over this step: the mean of its sub-steps' gusts
    std::array<Vec3, kGustBlock> ahead{};  // the next steps' gusts; ahead[next] is the next one
    int next = 0;
    NormalRng rng;
  };
  // Fills ahead[0..kGustBlock) with the next steps' gusts (the exact OU step from last).
  static void fill_gusts(WindRuntime& w) noexcept;

  // Force of the thread on the box (the vehicle gets its opposite).
  Vec3 thread_force_on_box(const PayloadRuntime& payload, const Vec3& p, const Vec3& v,
                           const BoxState& box) const noexcept;

  std::vector<HoldRuntime> holds_;
  std::vector<PayloadRuntime> payloads_;
  std::vector<WindRuntime> winds_;
  double mass_scale_ = 1.0;
  double thrust_scale_ = 1.0;
  Vec3 attitude_bias_ = Vec3::Zero();
  double gravity_ = 9.81;
  double dt_ = 1e-3;
};

}  // namespace manreg
