// Projector against an independent dense brute-force oracle written here: the cost straight
// from P, the curve sampled 100x finer than the projector's table, each basin refined by
// golden section and then by bisection on the sign of the oracle's own derivative.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Cholesky>

#include "manreg/gains.hpp"
#include "manreg/projection.hpp"
#include "manreg/trajectory.hpp"
#include "test_support.hpp"

using manreg::Gains;
using manreg::kPi;
using manreg::Mat7;
using manreg::ProjectionResult;
using manreg::ProjectionStatus;
using manreg::Projector;
using manreg::ProjectorOptions;
using manreg::StateJet;
using manreg::Trajectory;
using manreg::Vec3;
using manreg::Vec7;
using manreg_test::uniform;
using manreg_test::uniform3;

namespace {

const std::string kFigure8 =
    "crazyswarm2__crazyflie_examples__crazyflie_examples__data__figure8.csv";

// ---------------------------------------------------------------- the oracle

double oracle_wrap(double a) { return std::remainder(a, 2.0 * kPi); }

double oracle_cost(const Mat7& P, const Vec7& z, const Vec7& zd) {
  Vec7 e = z - zd;
  e(6) = oracle_wrap(e(6));
  return e.dot(P * e);
}

struct OracleMin {
  double tau = 0.0;
  double cost = 0.0;
};

struct OracleAnswer {
  OracleMin best;
  OracleMin second;  // the best other local minimum, separated from best (cost inf if none)
};

double cyclic_distance(double a, double b, double T, bool periodic) {
  double d = std::abs(a - b);
  if (periodic) {
    d = std::fmod(d, T);
    d = std::min(d, T - d);
  }
  return d;
}

class Oracle {
 public:
  Oracle(const Trajectory& t, const Mat7& P, int samples) : t_(t), P_(P) {
    periodic_ = t.periodic();
    T_ = t.duration();
    n_ = samples;
    h_ = periodic_ ? T_ / n_ : T_ / (n_ - 1);
    states_.resize(static_cast<std::size_t>(n_));
    for (int i = 0; i < n_; ++i) states_[static_cast<std::size_t>(i)] = t.state(tau(i));
  }

  double tau(int i) const { return (!periodic_ && i == n_ - 1) ? T_ : i * h_; }
  double cost(const Vec7& z, double tau) const { return oracle_cost(P_, z, t_.state(tau)); }
  double speed(double tau) const {
    StateJet j;
    t_.evaluate_state(tau, j);
    return std::sqrt(j.dz.dot(P_ * j.dz));
  }
  // d cost / d tau / 2 from the trajectory's own derivative.
  double slope(const Vec7& z, double tau) const {
    StateJet j;
    t_.evaluate_state(tau, j);
    Vec7 e = z - j.z;
    e(6) = oracle_wrap(e(6));
    return -e.dot(P_ * j.dz);
  }

  OracleAnswer solve(const Vec7& z) const {
    std::vector<double> c(static_cast<std::size_t>(n_));
    for (int i = 0; i < n_; ++i)
      c[static_cast<std::size_t>(i)] = oracle_cost(P_, z, states_[static_cast<std::size_t>(i)]);
    std::vector<int> minima;
    for (int i = 0; i < n_; ++i) {
      const double left = (i > 0) ? c[i - 1] : (periodic_ ? c[n_ - 1] : INFINITY);
      const double right = (i < n_ - 1) ? c[i + 1] : (periodic_ ? c[0] : INFINITY);
      if (c[i] <= left && c[i] < right) minima.push_back(i);
    }
    if (minima.empty()) minima.push_back(int(std::min_element(c.begin(), c.end()) - c.begin()));
    std::sort(minima.begin(), minima.end(), [&](int a, int b) { return c[a] < c[b]; });
    if (minima.size() > 8) minima.resize(8);
    std::vector<OracleMin> refined;
    for (int i : minima) refined.push_back(refine(z, i));
    // Piecewise data jumps at its knots by its rounding: a minimum can be a one-sided limit.
    if (t_.kind() == Trajectory::Kind::piecewise_polynomial) {
      double knot = 0.0;
      for (double d : t_.piece_durations()) {
        for (double tau :
             {knot, std::nextafter(knot, -INFINITY), knot + d, std::nextafter(knot + d, -INFINITY)})
          if (tau >= 0.0 && tau <= T_) refined.push_back(OracleMin{tau, cost(z, tau)});
        knot += d;
      }
    }
    std::sort(refined.begin(), refined.end(),
              [](const OracleMin& a, const OracleMin& b) { return a.cost < b.cost; });
    OracleAnswer out;
    out.best = refined[0];
    out.second.cost = INFINITY;
    for (std::size_t k = 1; k < refined.size(); ++k)
      if (cyclic_distance(refined[k].tau, out.best.tau, T_, periodic_) > 1e-6) {
        out.second = refined[k];
        break;
      }
    return out;
  }

 private:
  OracleMin refine(const Vec7& z, int i) const {
    double lo = tau(i) - h_, hi = tau(i) + h_;
    if (!periodic_) {
      lo = std::max(lo, 0.0);
      hi = std::min(hi, T_);
    }
    // Golden section on the cost.
    const double r = 0.5 * (std::sqrt(5.0) - 1.0);
    double a = lo, b = hi;
    double x1 = b - r * (b - a), x2 = a + r * (b - a);
    double f1 = cost(z, x1), f2 = cost(z, x2);
    for (int k = 0; k < 80 && b - a > 1e-13; ++k) {
      if (f1 < f2) {
        b = x2;
        x2 = x1;
        f2 = f1;
        x1 = b - r * (b - a);
        f1 = cost(z, x1);
      } else {
        a = x1;
        x1 = x2;
        f1 = f2;
        x2 = a + r * (b - a);
        f2 = cost(z, x2);
      }
    }
    double best = 0.5 * (a + b);
    // The ends of a finite curve.
    for (double end : {lo, hi})
      if (cost(z, end) < cost(z, best)) best = end;
    // Bisection on the slope's sign around it, which resolves tau below sqrt(eps).
    for (double w = 1e-8; w <= h_; w *= 4.0) {
      double s_lo = std::max(lo, best - w), s_hi = std::min(hi, best + w);
      if (!(slope(z, s_lo) < 0.0 && slope(z, s_hi) > 0.0)) continue;
      for (int k = 0; k < 200; ++k) {
        const double m = 0.5 * (s_lo + s_hi);
        if (m <= s_lo || m >= s_hi) break;
        (slope(z, m) > 0.0 ? s_hi : s_lo) = m;
      }
      const double m = 0.5 * (s_lo + s_hi);
      best = m;  // the cost itself is too flat here to compare
      break;
    }
    OracleMin out;
    out.tau = best;
    out.cost = cost(z, best);
    return out;
  }

  const Trajectory& t_;
  Mat7 P_;
  bool periodic_ = false;
  double T_ = 0.0, h_ = 0.0;
  int n_ = 0;
  std::vector<Vec7> states_;
};

// ---------------------------------------------------------------- fixtures

Mat7 random_block_metric() {
  Gains g;
  for (int i = 0; i < 3; ++i) {
    g.kp[i] = uniform(1.0, 40.0);
    g.kd[i] = uniform(1.0, 15.0);
  }
  g.ki.setZero();
  g.kpsi = uniform(0.5, 5.0);
  return manreg::lyapunov_metric(g).P_z;
}

// Dense, with yaw coupled to p and v: exercises the general scan path.
Mat7 random_dense_metric() {
  Mat7 A = Mat7::Random();
  return A * A.transpose() + 0.2 * Mat7::Identity();
}

Mat7 isotropic_metric() { return manreg::lyapunov_metric(Gains::crazyflie_pd()).P_z; }

Trajectory random_circle() {
  return Trajectory::circle(uniform3(-2, 2), uniform(0.3, 2.0), uniform(0.2, 2.0), uniform(-3, 3),
                            uniform(-3, 3), uniform(0, 1) < 0.5 ? 1 : -1);
}
Trajectory random_line() {
  const Vec3 a = uniform3(-2, 2);
  return Trajectory::line(a, a + uniform3(-2, 2) + Vec3(1.0, 0, 0), uniform(0.2, 2.0),
                          uniform(-3, 3));
}
Trajectory random_lemniscate() {
  return Trajectory::lemniscate(uniform3(-1, 1), uniform(0.5, 2.0), uniform(0.3, 1.5),
                                uniform(4.0, 12.0), uniform(-3, 3));
}
Trajectory standard_turn() {
  return Trajectory::turn(Vec3(0, 0, -1), 0.3, 0.5 * kPi, 1.0, 3.0, 3.0, 0.5, 1.0, 0.2);
}
Trajectory crazyswarm_figure8() {
  return Trajectory::from_crazyswarm_csv(manreg_test::data_dir() + "/" + kFigure8);
}
// A straight line whose yaw turns twice: the table's wrapped yaw channel must not split it.
Trajectory spinning_line() {
  const int C = Trajectory::kCoefficients;
  const double T = 4.0;
  std::vector<double> coefficients(static_cast<std::size_t>(Trajectory::kChannels * C), 0.0);
  coefficients[0 * C + 1] = 0.5;            // x = 0.5 t
  coefficients[2 * C + 0] = -1.0;           // z = -1
  coefficients[3 * C + 1] = 4.0 * kPi / T;  // yaw = 4 pi t / T
  return Trajectory::piecewise_polynomial({T}, coefficients, false);
}

Vec7 random_state_near(const Trajectory& t, double tau, double scale) {
  Vec7 z = t.state(tau);
  z.head<3>() += scale * uniform3(-1, 1);
  z.segment<3>(3) += scale * uniform3(-1, 1);
  z(6) += uniform(-kPi, kPi);
  return z;
}

bool finite_result(const ProjectionResult& r) {
  return std::isfinite(r.tau) && std::isfinite(r.cost) && std::isfinite(r.gradient);
}

// Global (and warm from a random start) against the oracle on random states near t.
void check_against_oracle(const Trajectory& t, const Mat7& P, int queries, int table_size,
                          const char* name) {
  ProjectorOptions o;
  o.table_size = table_size;
  const Projector proj(t, P, o);
  const Oracle oracle(t, P, 100 * table_size);
  const double T = t.duration();
  int unique = 0, tau_checked = 0;
  for (int k = 0; k < queries; ++k) {
    const double scales[3] = {0.01, 0.2, 1.0};
    const Vec7 z = random_state_near(t, uniform(0.0, T), scales[k % 3]);
    const OracleAnswer want = oracle.solve(z);
    const ProjectionResult got = proj.project_global(z);
    const std::string label = name;
    CAPTURE(label);
    CAPTURE(k);
    CAPTURE(got.tau);
    CAPTURE(want.best.tau);
    CAPTURE(want.second.cost);
    const std::string got_status = manreg::to_string(got.status);
    CAPTURE(got_status);
    CAPTURE(got.iterations);
    CAPTURE(got.gradient);
    REQUIRE(finite_result(got));
    // Never worse than the oracle.
    CHECK(got.cost <= want.best.cost * (1.0 + 1e-12) + 1e-20);
    // The reported cost is the cost at the reported tau.
    CHECK(std::abs(got.cost - oracle.cost(z, got.tau)) <= 1e-12 * (1.0 + got.cost));
    const bool is_unique = want.second.cost > want.best.cost * (1.0 + 1e-6) + 1e-12;
    if (is_unique) {
      ++unique;
      // Degenerate only where the curve stands still (the rest-to-rest ends).
      if (got.status == ProjectionStatus::degenerate) CHECK(oracle.speed(want.best.tau) < 1e-6);
      const double d = cyclic_distance(got.tau, want.best.tau, T, t.periodic());
      // A well-conditioned smooth minimum: tau to 1e-9 s (Newton's critical point). At a
      // kink (a knot, or the yaw wrap of a coupled metric) only the cost is resolved, to its
      // tolerance (projection.hpp): tau to that over the smaller one-sided slope.
      const double curvature = std::abs(proj.cost(z, want.best.tau + 1e-4) +
                                        proj.cost(z, want.best.tau - 1e-4) - 2.0 * want.best.cost) /
                               1e-8;
      if (curvature > 1e-3 * (1.0 + want.best.cost)) {
        ++tau_checked;
        const double e = 1e-7;
        const double left = (want.best.cost - proj.cost(z, want.best.tau - e)) / e;
        const double right = (proj.cost(z, want.best.tau + e) - want.best.cost) / e;
        const bool kink = std::abs(left - right) > 1e-3 * (1.0 + std::abs(left) + std::abs(right));
        const double cost_tolerance = 1e-9 * want.best.cost + 1e-15 * (1.0 + z.dot(P * z));
        const double slope = std::max(std::min(std::abs(left), std::abs(right)), 1e-300);
        CHECK(d <= (kink ? 1e-9 + 2.0 * cost_tolerance / slope : 1e-9));
      }
    }
    // Warm from anywhere: a local answer is only kept when no other part can be closer.
    const double tau_prev = uniform(0.0, T);
    const ProjectionResult warm = proj.project_warm(z, tau_prev);
    CAPTURE(tau_prev);
    CAPTURE(warm.tau);
    const std::string warm_status = manreg::to_string(warm.status);
    CAPTURE(warm_status);
    REQUIRE(finite_result(warm));
    CHECK(warm.cost <= want.best.cost * (1.0 + 1e-9) + 1e-20);
  }
  MESSAGE(name << ": " << unique << " unique minimizers, " << tau_checked << " tau checks");
  CHECK(unique > queries / 2);
}

}  // namespace

TEST_SUITE("projection") {
  TEST_CASE("options and metric are validated") {
    const Trajectory t = Trajectory::circle(Vec3::Zero(), 1.0, 1.0);
    const Mat7 P = isotropic_metric();
    CHECK_NOTHROW(ProjectorOptions{}.validate());
    auto bad = [&](auto edit) {
      ProjectorOptions o;
      edit(o);
      CHECK_THROWS_AS(o.validate(), std::invalid_argument);
      CHECK_THROWS_AS(Projector(t, P, o), std::invalid_argument);
    };
    bad([](ProjectorOptions& o) { o.table_size = 3; });
    bad([](ProjectorOptions& o) { o.table_size = -1; });
    bad([](ProjectorOptions& o) { o.max_iterations = 0; });
    bad([](ProjectorOptions& o) { o.tau_tolerance = 0.0; });
    bad([](ProjectorOptions& o) { o.tau_tolerance = NAN; });
    bad([](ProjectorOptions& o) { o.gradient_tolerance = -1.0; });
    bad([](ProjectorOptions& o) { o.warm_window = -0.1; });
    bad([](ProjectorOptions& o) { o.hysteresis = 1.0; });
    bad([](ProjectorOptions& o) { o.degenerate_speed = INFINITY; });

    Mat7 asym = P;
    asym(0, 3) += 0.1;
    CHECK_THROWS_AS(Projector(t, asym), std::invalid_argument);
    Mat7 indefinite = P;
    indefinite(2, 2) = -1.0;
    CHECK_THROWS_AS(Projector(t, indefinite), std::invalid_argument);
    Mat7 singular = P;
    singular.row(6).setZero();
    singular.col(6).setZero();
    CHECK_THROWS_AS(Projector(t, singular), std::invalid_argument);
    Mat7 nan = P;
    nan(1, 1) = NAN;
    CHECK_THROWS_AS(Projector(t, nan), std::invalid_argument);
    try {
      Projector(t, asym);
    } catch (const std::invalid_argument& e) {
      CHECK(std::string(e.what()).find("symmetric") != std::string::npos);
    }
  }

  TEST_CASE("status names") {
    CHECK(std::string(manreg::to_string(ProjectionStatus::converged)) == "converged");
    CHECK(std::string(manreg::to_string(ProjectionStatus::clamped_start)) == "clamped_start");
    CHECK(std::string(manreg::to_string(ProjectionStatus::clamped_end)) == "clamped_end");
    CHECK(std::string(manreg::to_string(ProjectionStatus::degenerate)) == "degenerate");
    CHECK(std::string(manreg::to_string(ProjectionStatus::fell_back_to_global)) ==
          "fell_back_to_global");
    CHECK(std::string(manreg::to_string(ProjectionStatus::not_converged)) == "not_converged");
    CHECK(std::string(manreg::to_string(ProjectionStatus::invalid_input)) == "invalid_input");
  }

  TEST_CASE("table geometry") {
    const Trajectory circle = Trajectory::circle(Vec3::Zero(), 1.0, 2.0);
    const Projector a(circle, isotropic_metric());
    CHECK(a.table_size() == 2000);
    CHECK(a.table_spacing() == doctest::Approx(circle.duration() / 2000));  // one period, wraps
    const Trajectory line = Trajectory::line(Vec3::Zero(), Vec3(3, 0, 0), 1.0);
    ProjectorOptions o;
    o.table_size = 31;
    const Projector b(line, isotropic_metric(), o);
    CHECK(b.table_spacing() == doctest::Approx(3.0 / 30));  // both ends included
    CHECK(b.metric() == isotropic_metric());
  }

  TEST_CASE("cost is the direct P-norm with wrapped yaw") {
    const Trajectory t = random_lemniscate();
    const Mat7 P = random_dense_metric();
    const Projector proj(t, P);
    for (int k = 0; k < 50; ++k) {
      const double tau = uniform(-5.0, 20.0);
      Vec7 z = random_state_near(t, uniform(0.0, 10.0), 0.5);
      z(6) += 2.0 * kPi * std::round(uniform(-3, 3));
      CHECK(proj.cost(z, tau) == doctest::Approx(oracle_cost(P, z, t.state(tau))).epsilon(1e-12));
    }
    CHECK(proj.cost(Vec7::Constant(NAN), 0.0) == INFINITY);
    CHECK(proj.cost(Vec7::Zero(), NAN) == INFINITY);
  }

  TEST_CASE("global projection matches the dense oracle") {
    // 128-sample tables so that the 100x finer oracle stays cheap.
    for (int rep = 0; rep < 2; ++rep) {
      const Mat7 P = rep == 0 ? random_block_metric() : random_dense_metric();
      check_against_oracle(random_circle(), P, 220, 128, "circle");
      check_against_oracle(random_line(), P, 120, 128, "line");
      check_against_oracle(random_lemniscate(), P, 220, 128, "lemniscate");
      check_against_oracle(standard_turn(), P, 200, 128, "turn");
      check_against_oracle(crazyswarm_figure8(), P, 220, 128, "crazyswarm figure8");
      check_against_oracle(spinning_line(), P, 120, 128, "spinning yaw");
    }
    // The default table (2000 samples) against a 200000-sample oracle, a few queries.
    check_against_oracle(crazyswarm_figure8(), random_block_metric(), 12, 2000, "figure8 auto");
  }

  TEST_CASE("a point on the curve projects to itself") {
    const Mat7 P = random_block_metric();
    const Trajectory curves[] = {random_circle(), random_lemniscate(), random_line(),
                                 standard_turn(), crazyswarm_figure8()};
    for (const Trajectory& t : curves) {
      const Projector proj(t, P);
      const double T = t.duration();
      for (int k = 0; k < 100; ++k) {
        // Away from the rest-to-rest ends, where z_d' = 0 and tau is not determined.
        const double tau0 = t.periodic() ? uniform(0.0, T) : uniform(0.1 * T, 0.9 * T);
        const Vec7 z = t.state(tau0);
        const ProjectionResult g = proj.project_global(z);
        CHECK(cyclic_distance(g.tau, tau0, T, t.periodic()) <= 1e-9);
        CHECK(g.cost <= 1e-18);
        CHECK(g.status == ProjectionStatus::converged);
        const ProjectionResult w =
            proj.project_warm(z, tau0 + uniform(-2.0, 2.0) * proj.table_spacing());
        CHECK(std::abs(w.tau - tau0) <= 1e-9);
        CHECK(w.status == ProjectionStatus::converged);
      }
    }
  }

  TEST_CASE("yaw is compared modulo a turn") {
    const Trajectory t = spinning_line();
    const Projector proj(t, random_block_metric());
    for (int k = 0; k < 50; ++k) {
      const double tau0 = uniform(0.2, 3.8);
      Vec7 z = t.state(tau0);
      z(6) += 2.0 * kPi * std::round(uniform(-5, 5));
      const ProjectionResult g = proj.project_global(z);
      CHECK(std::abs(g.tau - tau0) <= 1e-9);
      CHECK(g.cost <= 1e-18);
    }
  }

  TEST_CASE("periodic answers are unwrapped near the hint") {
    const Trajectory t = random_circle();
    const Projector proj(t, random_block_metric());
    const double T = t.duration();
    for (int k = 0; k < 50; ++k) {
      const double tau0 = uniform(0.0, T);
      const Vec7 z = t.state(tau0);
      const int turns = static_cast<int>(std::round(uniform(-20, 20)));
      const double hint = tau0 + turns * T + uniform(-0.3, 0.3) * T;
      const ProjectionResult g = proj.project_global(z, hint);
      CHECK(std::abs(g.tau - (tau0 + turns * T)) <= 1e-9 * (1.0 + std::abs(turns) * T));
      const ProjectionResult n = proj.project_global(z);
      CHECK(n.tau >= 0.0);
      CHECK(n.tau < T);
      const ProjectionResult w = proj.project_warm(z, tau0 + turns * T + 1e-3 * T);
      CHECK(std::abs(w.tau - (tau0 + turns * T)) <= 1e-9 * (1.0 + std::abs(turns) * T));
    }
  }

  TEST_CASE("finite maneuvers clamp at their ends") {
    const Vec3 a(0, 0, -1), b(4, 0, -1);
    const Trajectory t = Trajectory::line(a, b, 2.0);
    const Projector proj(t, isotropic_metric());
    Vec7 before = t.state(0.0);
    before.head<3>() = a - Vec3(1.0, 0.3, 0.0);
    Vec7 after = t.state(t.duration());
    after.head<3>() = b + Vec3(0.5, -0.2, 0.1);
    const ProjectionResult s = proj.project_global(before);
    CHECK(s.tau == 0.0);
    CHECK(s.status == ProjectionStatus::clamped_start);
    CHECK(s.gradient >= 0.0);  // the cost rises into the maneuver
    const ProjectionResult e = proj.project_global(after);
    CHECK(e.tau == t.duration());
    CHECK(e.status == ProjectionStatus::clamped_end);
    CHECK(e.gradient <= 0.0);
    const ProjectionResult ws = proj.project_warm(before, 0.01);
    CHECK(ws.tau == 0.0);
    CHECK(ws.status == ProjectionStatus::clamped_start);
    const ProjectionResult we = proj.project_warm(after, t.duration() - 0.01);
    CHECK(we.tau == t.duration());
    CHECK(we.status == ProjectionStatus::clamped_end);
    // The KKT point against the oracle's bounded search.
    const Oracle oracle(t, isotropic_metric(), 20000);
    CHECK(oracle.solve(before).best.tau == doctest::Approx(0.0).epsilon(1e-12));
    CHECK(oracle.solve(after).best.tau == doctest::Approx(t.duration()).epsilon(1e-12));
    // Past the end the warm start is clipped into the maneuver.
    const ProjectionResult far = proj.project_warm(after, 1e6);
    CHECK(far.tau == t.duration());
  }

  TEST_CASE("warm mode keeps its branch through a figure-8 crossing") {
    const Mat7 P = isotropic_metric();
    const Trajectory lemniscate = Trajectory::lemniscate(Vec3(0, 0, -1), 1.5, 1.0, 8.0);
    const Trajectory figure8 = crazyswarm_figure8();
    const double crossings[2] = {4.0, 3.64};
    for (int c = 0; c < 2; ++c) {
      const Trajectory& t = c == 0 ? lemniscate : figure8;
      const Projector proj(t, P);
      const Oracle oracle(t, P, 40000);
      const double T = t.duration();
      // A fixed small offset: the true tau then moves on smoothly through the crossing.
      Vec7 offset;
      offset << 0.01 * uniform3(-1, 1), 0.01 * uniform3(-1, 1), uniform(-0.05, 0.05);
      const double start = crossings[c] - 0.8, stop = crossings[c] + 0.8, dt = 0.005;
      ProjectionResult r = proj.project_global(t.state(start) + offset, start);
      double tau = r.tau;
      int steps = 0, slow = 0;
      for (double tau0 = start + dt; tau0 < stop; tau0 += dt) {
        const Vec7 z = t.state(tau0) + offset;
        r = proj.project_warm(z, r.tau);
        REQUIRE(finite_result(r));
        CHECK(r.tau > tau);  // monotone
        tau = r.tau;
        CHECK(std::abs(r.tau - oracle.solve(z).best.tau) <= 1e-8);
        CHECK(std::abs(r.tau - tau0) < 0.05);  // on its own branch
        if (r.evaluations > 5) ++slow;
        ++steps;
      }
      (void)T;
      // The control-loop path stays at a few trajectory evaluations (three, the last at the
      // answer; two more where a piece boundary of the file, which jumps by its rounding, is
      // in the warm window).
      CHECK(slow <= steps / 10);
    }
  }

  TEST_CASE("degenerate places give a valid tau and say so") {
    const Mat7 P = isotropic_metric();  // same gains on x and y: a circle is round in P
    SUBCASE("circle centre at rest is equidistant from every tau") {
      const Vec3 c(1.0, -2.0, -1.5);
      const Trajectory t = Trajectory::circle(c, 1.2, 0.8, 0.4);
      const Projector proj(t, P);
      Vec7 z = Vec7::Zero();
      z.head<3>() = c;
      z(6) = 0.4;
      const ProjectionResult g = proj.project_global(z);
      CHECK(g.status == ProjectionStatus::degenerate);
      CHECK(finite_result(g));
      const ProjectionResult h = proj.project_global(z, 7.25);
      CHECK(h.status == ProjectionStatus::degenerate);
      CHECK(h.tau == doctest::Approx(7.25));
      const ProjectionResult w = proj.project_warm(z, 3.5);
      CHECK(w.status == ProjectionStatus::degenerate);
      CHECK(w.tau == doctest::Approx(3.5));
    }
    SUBCASE("the lemniscate's crossing between its two branches is a tie") {
      const double period = 8.0, w = 2.0 * kPi / period, ay = 1.0;
      const Trajectory t = Trajectory::lemniscate(Vec3::Zero(), 1.5, ay, period);
      const Projector proj(t, P);
      Vec7 z = Vec7::Zero();
      z(4) = ay * w;  // the mean of the two branch velocities at the crossing
      const ProjectionResult g = proj.project_global(z, 0.1);
      CHECK(g.status == ProjectionStatus::degenerate);
      const ProjectionResult g2 = proj.project_global(z, 0.5 * period + 0.1);
      CHECK(g2.status == ProjectionStatus::degenerate);
      // Each goes to the branch nearest its hint.
      CHECK(cyclic_distance(g.tau, 0.0, period, true) < 0.25 * period);
      CHECK(cyclic_distance(g2.tau, 0.5 * period, period, true) < 0.25 * period);
      CHECK(g.cost == doctest::Approx(g2.cost).epsilon(1e-9));
    }
    SUBCASE("hover: z_d' = 0 everywhere") {
      const int C = Trajectory::kCoefficients;
      std::vector<double> coefficients(static_cast<std::size_t>(Trajectory::kChannels * C), 0.0);
      coefficients[0 * C] = 1.0;
      coefficients[2 * C] = -1.0;
      const Trajectory t = Trajectory::piecewise_polynomial({3.0}, coefficients, false);
      const Projector proj(t, P);
      const Vec7 z = random_state_near(t, 1.0, 0.3);
      const ProjectionResult g = proj.project_global(z, 1.3);
      CHECK(g.status == ProjectionStatus::degenerate);
      CHECK(g.tau == doctest::Approx(1.3));
      const ProjectionResult w = proj.project_warm(z, 2.0);
      CHECK(w.status == ProjectionStatus::degenerate);
      CHECK(w.tau == doctest::Approx(2.0));
    }
    SUBCASE("the figure8 starts and ends at rest") {
      const Trajectory t = crazyswarm_figure8();
      const Projector proj(t, P);
      for (double hint : {0.0, 3.0, t.duration()}) {
        const ProjectionResult s = proj.project_global(t.state(0.0), hint);
        CHECK(s.status == ProjectionStatus::degenerate);
        CHECK(s.tau == doctest::Approx(0.0).epsilon(1e-6));
        const ProjectionResult e = proj.project_global(t.state(t.duration()), hint);
        // The file's coefficients have 6 decimals: its end is at rest only to about 1e-6.
        CHECK((e.status == ProjectionStatus::degenerate ||
               e.status == ProjectionStatus::clamped_end));
        CHECK(e.tau == doctest::Approx(t.duration()).epsilon(1e-6));
      }
    }
  }

  TEST_CASE("non-finite input gives a finite tau and invalid_input") {
    const Trajectory circle = random_circle();
    const Trajectory line = random_line();
    for (const Trajectory* t : {&circle, &line}) {
      const Projector proj(*t, random_block_metric());
      Vec7 z = t->state(0.3);
      for (double bad : {NAN, INFINITY, -INFINITY}) {
        for (int i = 0; i < 7; ++i) {
          Vec7 zb = z;
          zb(i) = bad;
          const ProjectionResult g = proj.project_global(zb);
          CHECK(g.status == ProjectionStatus::invalid_input);
          CHECK(finite_result(g));
          const ProjectionResult w = proj.project_warm(zb, 0.25);
          CHECK(w.status == ProjectionStatus::invalid_input);
          CHECK(finite_result(w));
          CHECK(w.tau == 0.25);
        }
        const ProjectionResult w = proj.project_warm(z, bad);
        CHECK(w.status == ProjectionStatus::invalid_input);
        CHECK(w.tau == 0.0);
        CHECK(finite_result(w));
        // A non-finite hint is no hint.
        const ProjectionResult g = proj.project_global(z, bad);
        CHECK(g.status == ProjectionStatus::converged);
        CHECK(g.tau == doctest::Approx(0.3).epsilon(1e-9));
      }
    }
  }

  TEST_CASE("queries allocate nothing") {
    const Trajectory t = crazyswarm_figure8();
    const Projector proj(t, random_block_metric());
    std::vector<Vec7> zs;
    for (int k = 0; k < 2000; ++k) zs.push_back(random_state_near(t, 0.002 * k, 0.02));
    std::vector<ProjectionResult> out(zs.size());
    double tau = 0.0, sum = 0.0;
    const long before = manreg_test::allocation_count();
    for (std::size_t k = 0; k < zs.size(); ++k) {
      const ProjectionResult r = proj.project_warm(zs[k], tau);
      tau = r.tau;
      sum += r.cost;
    }
    for (int k = 0; k < 50; ++k) sum += proj.project_global(zs[static_cast<std::size_t>(k)]).cost;
    proj.project_sequence(zs[0].data(), static_cast<int>(zs.size()), true, 0.0, out.data());
    const long after = manreg_test::allocation_count();
    CHECK(after == before);
    CHECK(std::isfinite(sum));
  }

  TEST_CASE("project_sequence is the chain of single calls") {
    const Trajectory t = random_lemniscate();
    const Projector proj(t, random_block_metric());
    const int n = 300;
    std::vector<double> Z(static_cast<std::size_t>(7 * n));
    for (int k = 0; k < n; ++k) {
      Vec7 z = random_state_near(t, 0.01 * k, 0.02);
      if (k == 100) z(2) = NAN;
      Eigen::Map<Vec7>(Z.data() + 7 * k) = z;
    }
    std::vector<ProjectionResult> warm(n), cold(n);
    proj.project_sequence(Z.data(), n, true, 0.0, warm.data());
    proj.project_sequence(Z.data(), n, false, 0.0, cold.data());
    double tau = 0.0;
    for (int k = 0; k < n; ++k) {
      const Vec7 z = Eigen::Map<const Vec7>(Z.data() + 7 * k);
      const ProjectionResult w = k == 0 ? proj.project_global(z, 0.0) : proj.project_warm(z, tau);
      if (w.status != ProjectionStatus::invalid_input) tau = w.tau;
      CHECK(warm[k].tau == w.tau);
      CHECK(warm[k].status == w.status);
      CHECK(cold[k].tau == proj.project_global(z, 0.0).tau);
    }
    CHECK(warm[100].status == ProjectionStatus::invalid_input);
  }

  TEST_CASE("uniqueness tube") {
    SUBCASE("a circle: c* from its whitened radius") {
      const double R = 1.3, V = 0.9;
      const Trajectory t = Trajectory::circle(Vec3(0, 0, -1), R, V, 0.2);
      const Mat7 P = isotropic_metric();
      const Projector proj(t, P);
      // Whitened, the circle is a circle of radius sqrt(R^2 Ppp + V^2 Pvv) (cross terms cancel
      // since position and velocity are orthogonal); parts turned by 90 degrees are sqrt(2)
      // radii apart, so c* = radius^2 / 2.
      const double radius = std::sqrt(R * R * P(0, 0) + V * V * P(3, 3));
      const auto tube = proj.uniqueness_tube();
      CHECK(tube.rho_local == doctest::Approx(radius).epsilon(1e-6));
      // (Both a little below: the tube is kept conservative by the sampling error.)
      CHECK(tube.bottleneck <= std::sqrt(2.0) * radius);
      CHECK(tube.bottleneck == doctest::Approx(std::sqrt(2.0) * radius).epsilon(0.015));
      CHECK(tube.c_star == doctest::Approx(0.5 * radius * radius).epsilon(0.03));
    }
    SUBCASE("a line: only the yaw circle bounds it") {
      // Straight (no curvature, no far part): what is left is yaw, whose error wraps at pi,
      // i.e. at a whitened distance of pi sqrt(P_psipsi).
      const Mat7 P = random_block_metric();
      const Projector proj(random_line(), P);
      const auto tube = proj.uniqueness_tube();
      CHECK(tube.rho_local == INFINITY);
      CHECK(tube.c_star <= kPi * kPi * P(6, 6));
      CHECK(tube.c_star == doctest::Approx(kPi * kPi * P(6, 6)).epsilon(0.02));
    }
    SUBCASE("states inside c* have one minimizer") {
      const Trajectory curves[] = {random_circle(), random_lemniscate()};
      for (const Trajectory& t : curves) {
        for (const Mat7& P : {random_block_metric(), random_dense_metric()}) {
          ProjectorOptions o;
          o.table_size = 400;
          const Projector proj(t, P, o);
          const auto tube = proj.uniqueness_tube();
          REQUIRE(tube.c_star > 0.0);
          REQUIRE(std::isfinite(tube.c_star));
          const Oracle oracle(t, P, 40000);
          const Eigen::LLT<Mat7> llt(P);
          for (int k = 0; k < 60; ++k) {
            // z = z_d(tau0) + W^-1 u with ||u|| just inside sqrt(c*): cost below c*.
            Vec7 u = Vec7::Random().normalized() * std::sqrt(tube.c_star) * uniform(0.5, 0.99);
            const Vec7 dz = llt.matrixU().solve(u);
            const Vec7 z = t.state(uniform(0.0, t.duration())) + dz;
            const OracleAnswer a = oracle.solve(z);
            REQUIRE(a.best.cost < tube.c_star);
            CHECK(a.second.cost > a.best.cost * (1.0 + 1e-6));
            const ProjectionResult g = proj.project_global(z);
            CHECK(g.status == ProjectionStatus::converged);
          }
        }
      }
    }
  }

}  // TEST_SUITE

TEST_CASE("branch hysteresis keeps the hinted end of a maneuver that ends where it starts") {
  // The Crazyswarm figure8 starts and ends at rest at one point: slowing into the end, the
  // vehicle is also near the speed-up out of the start. The oracle finds both minima.
  const Trajectory t = crazyswarm_figure8();
  const Mat7 P = manreg::lyapunov_metric(Gains{}).P_z;
  const double T = t.duration();
  const Oracle oracle(t, P, 40000);
  Vec7 z = t.state(T - 0.15);
  z.head<3>() += Vec3(0.004, -0.003, 0.002);
  const OracleAnswer a = oracle.solve(z);
  REQUIRE(a.best.tau > T - 0.5);  // on the end, where it is
  REQUIRE(a.second.tau < 0.5);    // and the start's speed-up, a little farther
  const double gap = a.second.cost - a.best.cost;
  REQUIRE(gap > 0.0);
  for (double scale : {0.0, 0.5, 2.0}) {
    ProjectorOptions o;
    o.hysteresis_cost = scale * gap;
    const Projector proj(t, P, o);
    CAPTURE(scale);
    // No hint, or a hint at the end: the argmin.
    CHECK(std::abs(proj.project_global(z).tau - a.best.tau) < 1e-7);
    CHECK(std::abs(proj.project_global(z, T - 0.1).tau - a.best.tau) < 1e-7);
    // A hint at the start: held there only while the end is closer by less than the gap.
    const ProjectionResult held = proj.project_global(z, 0.1);
    const double expected = scale > 1.0 ? a.second.tau : a.best.tau;
    CHECK(std::abs(held.tau - expected) < 1e-7);
    CHECK(held.status != ProjectionStatus::degenerate);
    const ProjectionResult warm = proj.project_warm(z, a.second.tau);
    CHECK(std::abs(warm.tau - expected) < 1e-7);
  }
}
