// Trajectory: derivatives against finite differences, flatness against the reduced model,
// the real Crazyswarm files, geometry of every kind, and argument validation.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <vector>

#include <Eigen/Geometry>

#include "manreg/model.hpp"
#include "manreg/trajectory.hpp"
#include "test_support.hpp"

using manreg::AttitudeCommand;
using manreg::FlatOutput;
using manreg::kPi;
using manreg::StateJet;
using manreg::Trajectory;
using manreg::Vec3;
using manreg::Vec4;
using manreg::Vec7;
using manreg::VehicleParams;

namespace {

using Vec14 = Eigen::Matrix<double, 14, 1>;

const std::string kFigure8 =
    "crazyswarm2__crazyflie_examples__crazyflie_examples__data__figure8.csv";

std::string data_file(const std::string& name) { return manreg_test::data_dir() + "/" + name; }

FlatOutput flat(const Trajectory& t, double tau) {
  FlatOutput f;
  t.evaluate(tau, f);
  return f;
}

StateJet jet(const Trajectory& t, double tau) {
  StateJet j;
  t.evaluate_state(tau, j);
  return j;
}

// [p, v, a, j, yaw, yaw_rate] and what should be its derivative [v, a, j, s, yaw_rate, yaw_accel].
Vec14 lower(const FlatOutput& f) {
  Vec14 x;
  x << f.p, f.v, f.a, f.j, f.yaw, f.yaw_rate;
  return x;
}
Vec14 upper(const FlatOutput& f) {
  Vec14 x;
  x << f.v, f.a, f.j, f.s, f.yaw_rate, f.yaw_accel;
  return x;
}

// Fourth-order central difference.
template <typename F>
auto diff5(const F& f, double tau, double h) {
  using Value = decltype(f(tau));  // a concrete vector: no lazy Eigen expression escapes
  const Value d =
      ((f(tau - 2 * h) - f(tau + 2 * h)) + 8.0 * (f(tau + h) - f(tau - h))) / (12.0 * h);
  return d;
}

// Checks every analytic derivative at tau against a finite difference of the one below it,
// both through evaluate() and through evaluate_state(). `scale` bounds the magnitudes.
void check_derivatives_at(const Trajectory& t, double tau, double h, double tol) {
  const Vec14 fd = diff5([&](double s) { return lower(flat(t, s)); }, tau, h);
  const Vec14 exact = upper(flat(t, tau));
  const double scale = 1.0 + exact.cwiseAbs().maxCoeff();
  INFO("tau = " << tau << ", fd = " << fd.transpose() << ", exact = " << exact.transpose());
  CHECK((fd - exact).cwiseAbs().maxCoeff() <= tol * scale);

  const Vec7 fd_z = diff5([&](double s) { return jet(t, s).z; }, tau, h);
  const Vec7 fd_dz = diff5([&](double s) { return jet(t, s).dz; }, tau, h);
  const StateJet j = jet(t, tau);
  const double jscale = 1.0 + std::max(j.dz.cwiseAbs().maxCoeff(), j.ddz.cwiseAbs().maxCoeff());
  CHECK((fd_z - j.dz).cwiseAbs().maxCoeff() <= tol * jscale);
  CHECK((fd_dz - j.ddz).cwiseAbs().maxCoeff() <= tol * jscale);
  // The state jet is the flat output rearranged.
  const FlatOutput f = flat(t, tau);
  Vec7 z;
  z << f.p, f.v, f.yaw;
  CHECK((j.z - z).cwiseAbs().maxCoeff() <= 1e-12 * (1.0 + z.cwiseAbs().maxCoeff()));
}

// Samples inside every piece (stencils never cross a joint) or, for analytic curves,
// across several periods including negative tau.
void check_derivatives(const Trajectory& t, double tol = 1e-6) {
  if (t.kind() == Trajectory::Kind::piecewise_polynomial) {
    double start = 0.0;
    for (double d : t.piece_durations()) {
      const double h = 1e-3 * std::min(1.0, d);
      for (double frac : {0.2, 0.5, 0.8}) check_derivatives_at(t, start + frac * d, h, tol);
      start += d;
    }
  } else {
    const double T = t.duration();
    for (int i = 0; i < 12; ++i) {
      const double tau = -T + 2.7 * T * i / 11.0;
      if (!t.periodic() && (tau < 0.01 * T || tau > 0.99 * T)) continue;
      check_derivatives_at(t, tau, 1e-3 * std::min(1.0, T), tol);
    }
  }
}

// Taylor value of a piece's channel, written out independently of the library's Horner.
double poly_derivative(const double* c, double t, int k) {
  double sum = 0.0;
  for (int i = k; i < Trajectory::kCoefficients; ++i) {
    double f = 1.0;
    for (int m = 0; m < k; ++m) f *= (i - m);
    sum += c[i] * f * std::pow(t, i - k);
  }
  return sum;
}

// Largest jump of the `order`-th derivative of channels 0..channels-1 over all joints.
double joint_gap(const Trajectory& t, int order, int channels = 3) {
  const auto& d = t.piece_durations();
  const auto& c = t.piece_coefficients();
  const int stride = Trajectory::kChannels * Trajectory::kCoefficients;
  double gap = 0.0;
  for (std::size_t i = 0; i + 1 < d.size(); ++i)
    for (int ch = 0; ch < channels; ++ch) {
      const double* left = c.data() + i * stride + ch * Trajectory::kCoefficients;
      const double* right = left + stride;
      gap = std::max(
          gap, std::abs(poly_derivative(left, d[i], order) - poly_derivative(right, 0.0, order)));
    }
  return gap;
}

Trajectory payload_turn(double angle = kPi / 2) {
  // The paper's payload experiment: 0.2 m/s, from [0.5, 0, -1].
  return Trajectory::turn(Vec3(0.5, 0.0, -1.0), 0.0, angle, 0.2, 1.0, 1.0, 0.2, 2.0);
}

Trajectory sampled_spline() {
  std::vector<double> times;
  std::vector<Vec3> positions;
  std::vector<double> yaw;
  double t = 0.3;
  for (int i = 0; i < 15; ++i) {
    times.push_back(t);
    positions.emplace_back(std::sin(t), 0.5 * std::cos(1.3 * t), -1.0 - 0.2 * t);
    yaw.push_back(0.4 * std::sin(t));
    t += 0.25 + 0.1 * ((i * 7) % 3);
  }
  return Trajectory::from_samples(times, positions, yaw);
}

std::vector<Trajectory> every_kind() {
  return {Trajectory::circle(Vec3(0.1, -0.2, -1.0), 0.5, 0.8, 0.3, 0.4, 1),
          Trajectory::circle(Vec3(0.0, 0.0, -1.0), 0.25, 0.1, 0.0, 0.0, -1),
          Trajectory::line(Vec3(0, 0, -1), Vec3(1, 2, -1.5), 0.7, -0.4),
          Trajectory::lemniscate(Vec3(0.0, 0.5, -1.2), 1.0, 0.6, 6.0, 0.2),
          payload_turn(),
          payload_turn(-2.0),
          Trajectory::from_crazyswarm_csv(data_file(kFigure8), Vec3(0.0, 0.0, -1.0)),
          sampled_spline()};
}

}  // namespace

TEST_CASE("trajectory: analytic derivatives agree with finite differences for every kind") {
  for (const Trajectory& t : every_kind()) {
    INFO("kind " << static_cast<int>(t.kind()) << ", duration " << t.duration());
    check_derivatives(t);
  }
}

TEST_CASE("trajectory: u_d(tau) drives the reduced model along z_d'(tau)") {
  const VehicleParams vehicle = VehicleParams::crazyflie();
  for (const Trajectory& t : every_kind()) {
    for (int i = 0; i <= 40; ++i) {
      const double tau = t.duration() * (i / 40.0) * 0.999 + 1e-4;
      const StateJet j = jet(t, tau);
      const AttitudeCommand u = t.input(vehicle, tau);
      const Vec7 xdot = manreg::reduced_dynamics(vehicle, j.z, u.as_vector());
      INFO("kind " << static_cast<int>(t.kind()) << ", tau " << tau);
      CHECK((xdot - j.dz).cwiseAbs().maxCoeff() <= 1e-9);
    }
  }
}

TEST_CASE("trajectory: circle geometry, direction and periodic wrap") {
  const Vec3 c(0.3, -0.1, -1.0);
  const double r = 0.25, speed = 0.1;
  const Trajectory t = Trajectory::circle(c, r, speed, 0.2);
  CHECK(t.kind() == Trajectory::Kind::circle);
  CHECK(t.periodic());
  CHECK(t.duration() == doctest::Approx(2 * kPi * r / speed).epsilon(1e-12));
  // phase 0: north of the centre, moving east (direction +1 is clockwise from above).
  const FlatOutput f0 = flat(t, 0.0);
  CHECK((f0.p - (c + Vec3(r, 0, 0))).norm() < 1e-12);
  CHECK((f0.v - Vec3(0, speed, 0)).norm() < 1e-12);
  CHECK(f0.yaw == doctest::Approx(0.2));
  const FlatOutput back = flat(Trajectory::circle(c, r, speed, 0.0, 0.0, -1), 0.0);
  CHECK((back.v - Vec3(0, -speed, 0)).norm() < 1e-12);
  for (int i = 0; i < 20; ++i) {
    const double tau = manreg_test::uniform(-50.0, 50.0);
    const FlatOutput f = flat(t, tau);
    CHECK(std::abs((f.p - c).norm() - r) < 1e-12);
    CHECK(std::abs(f.v.norm() - speed) < 1e-12);
    CHECK(std::abs(f.a.norm() - speed * speed / r) < 1e-12);  // centripetal
    CHECK(f.a.dot(f.p - c) < 0.0);
    for (int k : {-3, -1, 1, 4}) {
      const StateJet a = jet(t, tau), b = jet(t, tau + k * t.duration());
      CHECK((a.z - b.z).cwiseAbs().maxCoeff() < 1e-9);
      CHECK((a.dz - b.dz).cwiseAbs().maxCoeff() < 1e-9);
      CHECK((a.ddz - b.ddz).cwiseAbs().maxCoeff() < 1e-9);
    }
  }
}

TEST_CASE("trajectory: the circle's own sine and cosine are libm's to a few ulp") {
  // Unit circle at 1 m/s about the origin: p = [cos a, sin a, 0], v = [-sin a, cos a, 0]
  // with a = phase + tau, over phases of several turns either way.
  for (int i = 0; i < 20000; ++i) {
    const double phase = manreg_test::uniform(-20.0, 20.0);
    const Trajectory t = Trajectory::circle(Vec3::Zero(), 1.0, 1.0, 0.0, phase);
    const double tau = manreg_test::uniform(0.0, t.duration());
    const StateJet j = jet(t, tau);
    const double a = phase + tau;
    CHECK(std::abs(j.z(0) - std::cos(a)) <= 4e-16);
    CHECK(std::abs(j.z(1) - std::sin(a)) <= 4e-16);
    CHECK(std::abs(j.dz(0) + std::sin(a)) <= 4e-16);
    CHECK(std::abs(j.dz(1) - std::cos(a)) <= 4e-16);
  }
}

TEST_CASE("trajectory: lemniscate crosses itself at the centre") {
  const Vec3 c(1.0, 2.0, -1.5);
  const Trajectory t = Trajectory::lemniscate(c, 1.2, 0.8, 8.0);
  CHECK(t.periodic());
  CHECK(t.duration() == doctest::Approx(8.0));
  const FlatOutput a = flat(t, 0.0), b = flat(t, 4.0);
  CHECK((a.p - c).norm() < 1e-12);
  CHECK((b.p - c).norm() < 1e-12);
  CHECK(a.v.dot(b.v) < 0.0);  // the two branches point apart... in x
  CHECK(a.v.x() * b.v.x() < 0.0);
  CHECK(a.v.y() * b.v.y() > 0.0);  // ... and cross in y: a figure 8
  // Extremes: x reaches +-half_length at a quarter period, y +-half_width/2 at an eighth.
  CHECK(flat(t, 2.0).p.x() == doctest::Approx(c.x() + 1.2));
  CHECK(flat(t, 1.0).p.y() == doctest::Approx(c.y() + 0.4));
}

TEST_CASE("trajectory: a line is finite and holds its ends at rest") {
  const Vec3 a(0, 0, -1), b(3, 4, -1);
  const Trajectory t = Trajectory::line(a, b, 2.0, 0.5);
  CHECK_FALSE(t.periodic());
  CHECK(t.duration() == doctest::Approx(2.5));
  CHECK((flat(t, 0.0).p - a).norm() < 1e-12);
  CHECK((flat(t, 2.5).p - b).norm() < 1e-12);
  CHECK((flat(t, 1.0).v - Vec3(1.2, 1.6, 0)).norm() < 1e-12);
  for (double tau : {-1.0, -1e9, 2.5 + 1e-9, 7.0, 1e300}) {
    const FlatOutput f = flat(t, tau);
    CHECK((f.p - (tau < 0 ? a : b)).norm() < 1e-12);
    CHECK(f.v.norm() == 0.0);
    CHECK(f.a.norm() == 0.0);
    CHECK(f.j.norm() == 0.0);
    CHECK(f.s.norm() == 0.0);
    CHECK(f.yaw == 0.5);
    CHECK(f.yaw_rate == 0.0);
    const StateJet j = jet(t, tau);
    CHECK(j.dz.segment<3>(0).norm() == 0.0);
    CHECK(j.dz.tail<4>().norm() == 0.0);
    CHECK(j.ddz.norm() == 0.0);
  }
}

TEST_CASE("trajectory: finite piecewise curves hold their ends, state() is z") {
  const Trajectory t = Trajectory::from_crazyswarm_csv(data_file(kFigure8), Vec3(1, 2, -3));
  const FlatOutput end = flat(t, t.duration());
  const FlatOutput after = flat(t, t.duration() + 5.0);
  CHECK((after.p - end.p).norm() == 0.0);
  CHECK(after.v.norm() + after.a.norm() + after.j.norm() + after.s.norm() == 0.0);
  const FlatOutput before = flat(t, -3.0);
  CHECK((before.p - Vec3(1, 2, -3)).norm() < 1e-12);
  CHECK(before.v.norm() == 0.0);
  const Vec7 s = t.state(1.3);
  CHECK((s - jet(t, 1.3).z).norm() == 0.0);
}

TEST_CASE("trajectory: non-finite tau never gives NaN") {
  const VehicleParams vehicle;
  for (const Trajectory& t : every_kind())
    for (double tau : {std::nan(""), HUGE_VAL, -HUGE_VAL}) {
      const StateJet j = jet(t, tau);
      CHECK(j.z.allFinite());
      CHECK(j.dz.allFinite());
      CHECK(j.ddz.allFinite());
      const FlatOutput f = flat(t, tau);
      CHECK(f.s.allFinite());
      CHECK(std::isfinite(f.yaw_accel));
      CHECK(t.input(vehicle, tau).as_vector().allFinite());
    }
}

TEST_CASE("trajectory: evaluation allocates nothing") {
  const std::vector<Trajectory> kinds = every_kind();
  const VehicleParams vehicle;
  StateJet j;
  FlatOutput f;
  double sink = 0.0;
  const long before = manreg_test::allocation_count();
  for (const Trajectory& t : kinds)
    for (int i = 0; i < 100; ++i) {
      const double tau = -1.0 + 0.13 * i;
      t.evaluate_state(tau, j);
      t.evaluate(tau, f);
      sink += j.z(0) + f.s(0) + t.state(tau)(1) + t.input(vehicle, tau).thrust;
    }
  CHECK(manreg_test::allocation_count() == before);
  CHECK(std::isfinite(sink));
}

TEST_CASE("trajectory: Crazyswarm2 figure8, the golden file") {
  const Trajectory t = Trajectory::from_crazyswarm_csv(data_file(kFigure8));
  CHECK(t.kind() == Trajectory::Kind::piecewise_polynomial);
  CHECK_FALSE(t.periodic());
  CHECK(t.piece_count() == 10);
  CHECK(std::abs(t.duration() - 7.283185) < 1e-9);
  // Joints: the file's 6 printed decimals bound how well they meet. Continuous through
  // snap (to that rounding); the 5th derivative jumps (by up to ~370 m/s^5).
  CHECK(joint_gap(t, 0) < 2e-6);
  CHECK(joint_gap(t, 1) < 1e-5);
  CHECK(joint_gap(t, 2) < 1e-4);
  CHECK(joint_gap(t, 3) < 1e-3);
  CHECK(joint_gap(t, 4) < 1e-2);
  CHECK(joint_gap(t, 5) > 1.0);
  // Facts from the data README: at rest at the origin at both ends, z = 0, crosses the
  // origin at 3.64 s, peak speed 1.22 m/s, peak acceleration 3.07 m/s^2, 6.13 m long.
  const FlatOutput f0 = flat(t, 0.0), f1 = flat(t, t.duration());
  CHECK(f0.p.norm() < 1e-12);
  CHECK(f0.v.norm() < 1e-12);
  CHECK(f1.p.norm() < 1e-5);
  CHECK(f1.v.norm() < 1e-4);
  CHECK(flat(t, 3.64).p.norm() < 0.01);
  double vmax = 0.0, amax = 0.0, zmax = 0.0, length = 0.0;
  const int n = 20000;
  const double dt = t.duration() / n;
  for (int i = 0; i <= n; ++i) {
    const FlatOutput f = flat(t, i * dt);
    vmax = std::max(vmax, f.v.norm());
    amax = std::max(amax, f.a.norm());
    zmax = std::max(zmax, std::abs(f.p.z()));
    if (i > 0) length += (f.p - flat(t, (i - 1) * dt).p).norm();
  }
  CHECK(vmax == doctest::Approx(1.22).epsilon(0.005));
  CHECK(amax == doctest::Approx(3.07).epsilon(0.005));
  CHECK(length == doctest::Approx(6.13).epsilon(0.005));
  CHECK(zmax < 1e-12);
}

TEST_CASE("trajectory: NED conversion of the figure8 file at a hand-computed point") {
  // Row 2 of the file (piece 1, local time 0): x0 = 0.396058, y0 = -0.445604, x1 = 0.918033,
  // y1 = -0.684403, x2 = 0.128965, y2 = 0.888433, z = 0, yaw = 0 (z-up frame).
  const Vec3 offset(0.5, -0.25, -1.0);
  const Trajectory t = Trajectory::from_crazyswarm_csv(data_file(kFigure8), offset);
  const FlatOutput f = flat(t, 1.05);
  CHECK((f.p - (offset + Vec3(0.396058, 0.445604, 0.0))).norm() < 1e-12);
  CHECK((f.v - Vec3(0.918033, 0.684403, 0.0)).norm() < 1e-12);
  CHECK((f.a - Vec3(2 * 0.128965, -2 * 0.888433, 0.0)).norm() < 1e-12);
  // Inside piece 0 at local time 0.5: x = 0.830443 t^4 - 0.276140 t^5 - 0.384219 t^6
  // + 0.180493 t^7, y = -1.356107 t^4 + 0.688430 t^5 + 0.587426 t^6 - 0.329106 t^7.
  const double s = 0.5;
  const double x = 0.830443 * std::pow(s, 4) - 0.276140 * std::pow(s, 5) -
                   0.384219 * std::pow(s, 6) + 0.180493 * std::pow(s, 7);
  const double y = -1.356107 * std::pow(s, 4) + 0.688430 * std::pow(s, 5) +
                   0.587426 * std::pow(s, 6) - 0.329106 * std::pow(s, 7);
  CHECK((flat(t, s).p - (offset + Vec3(x, -y, 0.0))).norm() < 1e-12);
}

namespace {

// A row: duration, then x, y, z, yaw coefficients (8 each) in the file's z-up frame.
std::string row(double duration, std::vector<double> x, std::vector<double> y,
                std::vector<double> z, std::vector<double> yaw, bool trailing_comma = true) {
  std::ostringstream s;
  s.precision(17);
  s << duration;
  for (auto* ch : {&x, &y, &z, &yaw}) {
    ch->resize(8, 0.0);
    for (double c : *ch) s << "," << c;
  }
  if (trailing_comma) s << ",";
  return s.str();
}

}  // namespace

TEST_CASE("trajectory: Crazyswarm text: comments, blanks, trailing commas, frame, offset") {
  const std::string text =
      "duration,x^0,x^1,x^2,x^3,x^4,x^5,x^6,x^7,y^0,y^1,y^2,y^3,y^4,y^5,y^6,y^7,z^0,z^1,z^2,"
      "z^3,z^4,z^5,z^6,z^7,yaw^0,yaw^1,yaw^2,yaw^3,yaw^4,yaw^5,yaw^6,yaw^7,\n"
      "# a comment line\n"
      "\n" +
      row(1.0, {1, 2, 3}, {0, 0.5}, {1.0}, {0.0, 0.1}) + "\r\n" + "   \n" +
      row(2.0, {6, 8, 3}, {0.5, 0.5}, {1.0, 0.0, 0.25}, {0.1, 0.1}, false) + "  # trailing\n";
  const Vec3 offset(10, 20, 30);
  const Trajectory t = Trajectory::from_crazyswarm_text(text, offset);
  CHECK(t.piece_count() == 2);
  CHECK(t.duration() == doctest::Approx(3.0));
  // Piece 0 at 0.5: x = 1 + 2 (0.5) + 3 (0.25) = 2.75, y = 0.25, z = 1, yaw = 0.05 (z-up).
  const FlatOutput f = flat(t, 0.5);
  CHECK((f.p - Vec3(12.75, 19.75, 29.0)).norm() < 1e-12);
  CHECK((f.v - Vec3(5.0, -0.5, 0.0)).norm() < 1e-12);
  CHECK((f.a - Vec3(6.0, 0.0, 0.0)).norm() < 1e-12);
  CHECK(f.yaw == doctest::Approx(-0.05));
  CHECK(f.yaw_rate == doctest::Approx(-0.1));
  // Piece 1 at local 0.5 (tau 1.5): x = 6 + 4 + 0.75, y = 0.75, z = 1 + 0.0625.
  const FlatOutput g = flat(t, 1.5);
  CHECK((g.p - Vec3(20.75, 19.25, 30.0 - 1.0625)).norm() < 1e-12);
  CHECK(g.a.z() == doctest::Approx(-0.5));
  CHECK(g.yaw == doctest::Approx(-0.15));
}

TEST_CASE("trajectory: Crazyswarm pieces must join (max_gap)") {
  // Piece 1 ends at x = 1 + 2 = 3 (z-up); piece 2 starts 2 mm or 0.35 m further.
  const std::string first = row(1.0, {1, 2}, {0}, {1}, {0}) + "\n";
  const std::string near = row(1.0, {3.002}, {0}, {1}, {0}) + "\n";
  const std::string far = row(1.0, {3.0, 0.5}, {0.35}, {1}, {0}) + "\n";
  CHECK_THROWS_WITH_AS(Trajectory::from_crazyswarm_text("d\n" + first + far),
                       doctest::Contains("<text>:3: piece 2 starts 0.35 m from where piece 1 ends"),
                       std::invalid_argument);
  CHECK_THROWS_WITH_AS(Trajectory::from_crazyswarm_text("d\n" + first + near),
                       doctest::Contains("0.002 m"), std::invalid_argument);
  CHECK(Trajectory::from_crazyswarm_text("d\n" + first + near, Vec3::Zero(), 0.01).piece_count() ==
        2);
  const Trajectory jumpy = Trajectory::from_crazyswarm_text(
      "d\n" + first + far, Vec3::Zero(), std::numeric_limits<double>::infinity());
  CHECK(jumpy.state(1.0)(1) == doctest::Approx(-0.35));  // loaded as written (NED y = -y)
  CHECK_THROWS_WITH_AS(Trajectory::from_crazyswarm_text(first, Vec3::Zero(), -1.0),
                       doctest::Contains("max_gap = -1"), std::invalid_argument);
}

TEST_CASE("trajectory: Crazyswarm parse errors say where") {
  const std::string header = "duration,x^0\n";
  const std::string good = row(1.0, {1}, {0}, {0}, {0}) + "\n";
  std::string short_row = row(1.0, {1}, {0}, {0}, {0});
  short_row = short_row.substr(0, short_row.rfind(',', short_row.size() - 2)) + "\n";  // 32 numbers
  CHECK_THROWS_WITH_AS(Trajectory::from_crazyswarm_text(header + good + short_row),
                       doctest::Contains("line 3 has 32 numbers"), std::invalid_argument);
  CHECK_THROWS_WITH_AS(Trajectory::from_crazyswarm_text(header + good + "1.0,abc,2\n"),
                       doctest::Contains("'abc'"), std::invalid_argument);
  CHECK_THROWS_WITH_AS(Trajectory::from_crazyswarm_text(header + good + "1.0,abc,2\n"),
                       doctest::Contains(":3"), std::invalid_argument);
  CHECK_THROWS_WITH_AS(Trajectory::from_crazyswarm_text(header + row(0.0, {1}, {0}, {0}, {0})),
                       doctest::Contains("duration"), std::invalid_argument);
  CHECK_THROWS_WITH_AS(Trajectory::from_crazyswarm_text(header + "# nothing\n\n"),
                       doctest::Contains("no trajectory pieces"), std::invalid_argument);
  const std::string nan_row = row(1.0, {1, std::nan("")}, {0}, {0}, {0});
  CHECK_THROWS_WITH_AS(Trajectory::from_crazyswarm_text(header + nan_row),
                       doctest::Contains("not finite"), std::invalid_argument);
  CHECK_THROWS_WITH_AS(Trajectory::from_crazyswarm_csv("/nonexistent/dir/traj.csv"),
                       doctest::Contains("/nonexistent/dir/traj.csv"), std::invalid_argument);
  CHECK_THROWS_AS(Trajectory::from_crazyswarm_text(good, Vec3(std::nan(""), 0, 0)),
                  std::invalid_argument);
  // A headerless file is fine.
  CHECK(Trajectory::from_crazyswarm_text(good).piece_count() == 1);
}

TEST_CASE("trajectory: every Crazyswarm file in the data folder loads and is finite") {
  // Crazyswarm2's multi_trajectory traj0 (and the systemtest built from it) jumps 0.35 m
  // between two pieces: refused by default, loaded as written with max_gap = inf.
  int files = 0, jumps = 0;
  for (const auto& entry : std::filesystem::directory_iterator(manreg_test::data_dir())) {
    if (entry.path().extension() != ".csv") continue;
    ++files;
    INFO(entry.path().string());
    const bool jumpy = entry.path().filename().string().find("traj0") != std::string::npos;
    if (jumpy) {
      ++jumps;
      CHECK_THROWS_WITH_AS(Trajectory::from_crazyswarm_csv(entry.path().string()),
                           doctest::Contains("0.348 m from where piece"), std::invalid_argument);
    }
    const Trajectory t =
        Trajectory::from_crazyswarm_csv(entry.path().string(), Vec3::Zero(),
                                        jumpy ? std::numeric_limits<double>::infinity() : 1e-3);
    CHECK(t.piece_count() >= 1);
    CHECK(std::isfinite(t.duration()));
    CHECK(t.duration() > 0.0);
    bool finite = true;
    for (int i = 0; i <= 200; ++i) {
      const FlatOutput f = flat(t, t.duration() * i / 200.0);
      finite = finite && f.p.allFinite() && f.v.allFinite() && f.a.allFinite() && f.j.allFinite() &&
               f.s.allFinite() && std::isfinite(f.yaw + f.yaw_rate + f.yaw_accel);
    }
    CHECK(finite);
  }
  CHECK(files >= 100);
  CHECK(jumps == 2);
}

TEST_CASE("trajectory: turn geometry, corner speed and C^4 joints") {
  const Vec3 start(0.5, 0.0, -1.0);
  const double speed = 0.2, r = 0.2, leg = 1.0, ramp = 2.0;
  for (double angle : {kPi / 2, -kPi / 2, 2.0, 0.5}) {
    INFO("turn_angle " << angle);
    const double heading = 0.3;
    const Trajectory t = Trajectory::turn(start, heading, angle, speed, leg, leg, r, ramp);
    CHECK_FALSE(t.periodic());
    CHECK(t.piece_count() == 5);
    const Vec3 d1(std::cos(heading), std::sin(heading), 0);
    const Vec3 d2(std::cos(heading + angle), std::sin(heading + angle), 0);
    const Vec3 vertex = start + leg * d1;
    const Vec3 finish = vertex + leg * d2;
    const FlatOutput f0 = flat(t, 0.0), f1 = flat(t, t.duration());
    CHECK((f0.p - start).norm() < 1e-12);
    CHECK((f1.p - finish).norm() < 1e-9);
    CHECK(f0.v.norm() + f0.a.norm() + f0.j.norm() + f0.s.norm() < 1e-12);
    CHECK(f1.v.norm() + f1.a.norm() + f1.j.norm() + f1.s.norm() < 1e-9);
    for (int k = 0; k <= 4; ++k) CHECK(joint_gap(t, k, 4) < 1e-9);
    // Straight legs at full speed along the headings.
    const auto& d = t.piece_durations();
    const double b1 = d[0], b2 = b1 + d[1], b3 = b2 + d[2], b4 = b3 + d[3];
    CHECK((flat(t, 0.5 * (b1 + b2)).v - speed * d1).norm() < 1e-12);
    CHECK((flat(t, 0.5 * (b3 + b4)).v - speed * d2).norm() < 1e-12);
    // Speed ramps are monotone.
    double last = -1.0;
    for (int i = 0; i <= 100; ++i) {
      const double s = flat(t, b1 * i / 100.0).v.norm();
      CHECK(s >= last - 1e-15);
      last = s;
    }
    // Corner: positive angles turn right seen from above (north -> east in NED).
    const double sign = angle > 0 ? 1.0 : -1.0;
    const Vec3 normal(std::cos(heading + sign * kPi / 2), std::sin(heading + sign * kPi / 2), 0);
    const double cut = r * std::tan(std::abs(angle) / 2);
    const Vec3 centre = vertex - cut * d1 + r * normal;
    CHECK((centre + r * (-normal) - (vertex - cut * d1)).norm() < 1e-12);
    double speed_dev = 0.0, min_radius = HUGE_VAL, max_radius = 0.0;
    for (int i = 0; i <= 200; ++i) {
      const FlatOutput f = flat(t, b2 + (b3 - b2) * i / 200.0);
      speed_dev = std::max(speed_dev, std::abs(f.v.norm() - speed) / speed);
      min_radius = std::min(min_radius, (f.p - centre).norm());
      max_radius = std::max(max_radius, (f.p - centre).norm());
      CHECK(std::abs(f.p.z() - start.z()) < 1e-12);
      // Turning right (NED, z down) means v x a along +z: the path never bends the other way.
      CHECK(sign * f.v.cross(f.a).z() >= -1e-12);
    }
    CHECK(speed_dev < 0.03);
    // Zero acceleration at the corner's ends: it lies outside the arc, toward the vertex,
    // within half the arc-to-vertex gap (0.15 r at 90 degrees).
    const double vertex_gap = r / std::cos(std::abs(angle) / 2) - r;
    CHECK(min_radius >= r * (1.0 - 1e-9));
    CHECK(max_radius - r <= 0.5 * vertex_gap);
    if (std::abs(std::abs(angle) - kPi / 2) < 1e-12) CHECK(max_radius - r <= 0.15 * r);
    CHECK(flat(t, 1.0).yaw == 0.0);
  }
  // North -> east for +90 deg from heading 0.
  const Trajectory east = Trajectory::turn(Vec3::Zero(), 0.0, kPi / 2, 1.0, 5.0, 5.0, 1.0, 1.0);
  CHECK((flat(east, east.duration()).p - Vec3(5, 5, 0)).norm() < 1e-9);
  // Legs exactly as long as ramp + cut: no straight pieces.
  const Trajectory tight = Trajectory::turn(Vec3::Zero(), 0.0, kPi / 2, 1.0, 1.5, 1.5, 1.0, 1.0);
  CHECK(tight.piece_count() == 3);
  CHECK(joint_gap(tight, 1, 3) < 1e-9);
}

TEST_CASE("trajectory: sampled spline interpolates and reproduces quintics") {
  // A random quintic (with yaw) on non-uniform times: not-a-knot reproduces it exactly.
  // Its own seeded engine: the draw does not depend on which tests ran before.
  std::mt19937_64 engine(570);
  auto uniform = [&](double lo, double hi) {
    return std::uniform_real_distribution<double>(lo, hi)(engine);
  };
  std::vector<double> times;
  double t = -1.5;
  for (int i = 0; i < 23; ++i) {
    times.push_back(t);
    t += uniform(0.05, 0.4);
  }
  double c[4][6];
  for (auto& ch : c)
    for (double& x : ch) x = uniform(-1.0, 1.0);
  auto poly = [&](int ch, double x, int k) {
    double sum = 0.0;
    for (int i = k; i < 6; ++i) {
      double f = 1.0;
      for (int m = 0; m < k; ++m) f *= (i - m);
      sum += c[ch][i] * f * std::pow(x, i - k);
    }
    return sum;
  };
  // Yaw moves less than pi between samples, so that unwrapping leaves it alone: scaled so
  // that its largest step is 1 rad, whatever the draw.
  double largest_step = 0.0;
  for (std::size_t i = 1; i < times.size(); ++i)
    largest_step =
        std::max(largest_step, std::abs(poly(3, times[i], 0) - poly(3, times[i - 1], 0)));
  for (double& x : c[3]) x /= std::max(largest_step, 1.0);
  std::vector<Vec3> positions;
  std::vector<double> yaw;
  for (double x : times) {
    positions.emplace_back(poly(0, x, 0), poly(1, x, 0), poly(2, x, 0));
    yaw.push_back(poly(3, x, 0));
  }
  for (std::size_t i = 1; i < yaw.size(); ++i)
    REQUIRE(std::abs(yaw[i] - yaw[i - 1]) <= 1.0 + 1e-12);
  const Trajectory s = Trajectory::from_samples(times, positions, yaw);
  CHECK(s.kind() == Trajectory::Kind::piecewise_polynomial);
  CHECK(s.piece_count() == 23 - 5);
  CHECK(s.duration() == doctest::Approx(times.back() - times.front()).epsilon(1e-14));
  for (int i = 0; i <= 100; ++i) {
    const double tau = s.duration() * i / 100.0;
    const double x = tau + times.front();  // tau runs from the first sample
    const FlatOutput f = flat(s, tau);
    const Vec3 ders[5] = {f.p, f.v, f.a, f.j, f.s};
    for (int k = 0; k < 5; ++k)
      for (int ch = 0; ch < 3; ++ch)
        CHECK(ders[k](ch) == doctest::Approx(poly(ch, x, k)).epsilon(1e-7).scale(1.0));
    CHECK(f.yaw == doctest::Approx(poly(3, x, 0)).epsilon(1e-9));
    CHECK(f.yaw_rate == doctest::Approx(poly(3, x, 1)).epsilon(1e-8));
    CHECK(f.yaw_accel == doctest::Approx(poly(3, x, 2)).epsilon(1e-7).scale(1.0));
  }

  // Arbitrary data: passes through every sample, C^4 at the joints.
  const Trajectory w = sampled_spline();
  std::vector<double> tw;
  double tt = 0.3;
  for (int i = 0; i < 15; ++i) {
    const FlatOutput f = flat(w, tt - 0.3);
    CHECK((f.p - Vec3(std::sin(tt), 0.5 * std::cos(1.3 * tt), -1.0 - 0.2 * tt)).norm() < 1e-12);
    CHECK(std::abs(f.yaw - 0.4 * std::sin(tt)) < 1e-12);
    tt += 0.25 + 0.1 * ((i * 7) % 3);
  }
  for (int k = 0; k <= 4; ++k) CHECK(joint_gap(w, k, 4) < 1e-8);
  CHECK(joint_gap(w, 5, 3) > 1e-6);  // a spline, not one polynomial

  // Six samples: a single quintic.
  const std::vector<double> t6 = {0, 1, 2, 3, 4, 5};
  const std::vector<Vec3> p6(6, Vec3(1, 2, 3));
  const Trajectory one = Trajectory::from_samples(t6, p6);
  CHECK(one.piece_count() == 1);
  CHECK((flat(one, 2.5).p - Vec3(1, 2, 3)).norm() < 1e-12);
  CHECK(flat(one, 2.5).yaw == 0.0);
}

TEST_CASE("trajectory: sampled yaw is unwrapped before interpolation") {
  std::vector<double> times, yaw;
  std::vector<Vec3> positions;
  for (int i = 0; i < 30; ++i) {
    const double t = 0.5 * i;
    times.push_back(t);
    positions.emplace_back(t, 0, -1);
    yaw.push_back(manreg::wrap_angle(1.5 * t));  // wraps several times
  }
  const Trajectory s = Trajectory::from_samples(times, positions, yaw);
  for (int i = 0; i <= 50; ++i) {
    const double tau = s.duration() * i / 50.0;
    const FlatOutput f = flat(s, tau);
    CHECK(f.yaw == doctest::Approx(1.5 * tau).epsilon(1e-9));
    CHECK(f.yaw_rate == doctest::Approx(1.5).epsilon(1e-9));
  }
}

TEST_CASE("trajectory: piecewise_polynomial layout, periodic closing") {
  // One piece per channel: x = 1 + t^9, y = 2 t, z = -t^2, yaw = 0.5 t.
  std::vector<double> coeffs(40, 0.0);
  coeffs[0] = 1.0;
  coeffs[9] = 1.0;
  coeffs[10 + 1] = 2.0;
  coeffs[20 + 2] = -1.0;
  coeffs[30 + 1] = 0.5;
  const Trajectory t = Trajectory::piecewise_polynomial({2.0}, coeffs);
  const FlatOutput f = flat(t, 1.5);
  CHECK(f.p.x() == doctest::Approx(1.0 + std::pow(1.5, 9)));
  CHECK(f.s.x() == doctest::Approx(9 * 8 * 7 * 6 * std::pow(1.5, 5)));
  CHECK(f.p.y() == doctest::Approx(3.0));
  CHECK(f.a.z() == doctest::Approx(-2.0));
  CHECK(f.yaw == doctest::Approx(0.75));
  CHECK(f.yaw_accel == 0.0);

  // Periodic: the figure8 closes (within its printed precision) and wraps.
  const Trajectory fig = Trajectory::from_crazyswarm_csv(data_file(kFigure8));
  const Trajectory loop =
      Trajectory::piecewise_polynomial(fig.piece_durations(), fig.piece_coefficients(), true);
  CHECK(loop.periodic());
  const double T = loop.duration();
  CHECK((loop.state(1.0) - loop.state(1.0 + 3 * T)).norm() < 1e-9);
  CHECK((loop.state(1.0) - loop.state(1.0 - 2 * T)).norm() < 1e-9);
  CHECK((loop.state(T) - loop.state(0.0)).norm() < 1e-4);
  // A circle of two half-turn polynomials would need many terms; a line never closes.
  CHECK_THROWS_WITH_AS(Trajectory::piecewise_polynomial({2.0}, coeffs, true),
                       doctest::Contains("does not close"), std::invalid_argument);
  // Yaw closing modulo 2 pi is fine: constant position, yaw = 2 pi t / T.
  std::vector<double> spin(40, 0.0);
  spin[30 + 1] = 2 * kPi / 3.0;
  const Trajectory spinning = Trajectory::piecewise_polynomial({3.0}, spin, true);
  CHECK(spinning.state(4.0)(6) == doctest::Approx(2 * kPi / 3.0));
}

TEST_CASE("trajectory: invalid arguments throw std::invalid_argument naming them") {
  const Vec3 c(0, 0, -1);
  const double nan = std::nan("");
  using doctest::Contains;
#define MANREG_BAD(expr, name) CHECK_THROWS_WITH_AS(expr, Contains(name), std::invalid_argument)
  MANREG_BAD(Trajectory::circle(c, 0.0, 1.0), "radius");
  MANREG_BAD(Trajectory::circle(c, -1.0, 1.0), "radius");
  MANREG_BAD(Trajectory::circle(c, nan, 1.0), "radius");
  MANREG_BAD(Trajectory::circle(c, 1.0, 0.0), "speed");
  MANREG_BAD(Trajectory::circle(c, 1.0, HUGE_VAL), "speed");
  MANREG_BAD(Trajectory::circle(Vec3(nan, 0, 0), 1.0, 1.0), "center");
  MANREG_BAD(Trajectory::circle(c, 1.0, 1.0, nan), "yaw");
  MANREG_BAD(Trajectory::circle(c, 1.0, 1.0, 0.0, nan), "phase");
  MANREG_BAD(Trajectory::circle(c, 1.0, 1.0, 0.0, 0.0, 0), "direction");
  MANREG_BAD(Trajectory::circle(c, 1.0, 1.0, 0.0, 0.0, 2), "direction");
  MANREG_BAD(Trajectory::line(c, c, 1.0), "end");
  MANREG_BAD(Trajectory::line(c, Vec3(1, 0, 0), -1.0), "speed");
  MANREG_BAD(Trajectory::line(Vec3(0, nan, 0), c, 1.0), "start");
  MANREG_BAD(Trajectory::lemniscate(c, 0.0, 1.0, 5.0), "half_length_x");
  MANREG_BAD(Trajectory::lemniscate(c, 1.0, -1.0, 5.0), "half_width_y");
  MANREG_BAD(Trajectory::lemniscate(c, 1.0, 1.0, 0.0), "period");
  MANREG_BAD(Trajectory::turn(c, 0.0, 0.0, 0.2, 1, 1, 0.2, 2), "turn_angle");
  MANREG_BAD(Trajectory::turn(c, 0.0, kPi, 0.2, 1, 1, 0.2, 2), "turn_angle");
  MANREG_BAD(Trajectory::turn(c, nan, 1.0, 0.2, 1, 1, 0.2, 2), "heading");
  MANREG_BAD(Trajectory::turn(c, 0.0, 1.0, 0.0, 1, 1, 0.2, 2), "speed");
  MANREG_BAD(Trajectory::turn(c, 0.0, 1.0, 0.2, 0.3, 1, 0.2, 2), "leg_in");
  MANREG_BAD(Trajectory::turn(c, 0.0, 1.0, 0.2, 1, 0.3, 0.2, 2), "leg_out");
  MANREG_BAD(Trajectory::turn(c, 0.0, 1.0, 0.2, 1, 1, 0.0, 2), "corner_radius");
  MANREG_BAD(Trajectory::turn(c, 0.0, 1.0, 0.2, 1, 1, 0.2, 0.0), "ramp_time");
  MANREG_BAD(Trajectory::turn(c, 0.0, 1.0, 0.2, 1, 1, 0.2, 2, nan), "yaw");
  MANREG_BAD(Trajectory::piecewise_polynomial({}, {}), "durations");
  MANREG_BAD(Trajectory::piecewise_polynomial({1.0}, std::vector<double>(39, 0.0)), "coefficients");
  MANREG_BAD(Trajectory::piecewise_polynomial({0.0}, std::vector<double>(40, 0.0)), "durations[0]");
  MANREG_BAD(Trajectory::piecewise_polynomial({1.0, -1.0}, std::vector<double>(80, 0.0)),
             "durations[1]");
  std::vector<double> inf(40, 0.0);
  inf[17] = HUGE_VAL;
  MANREG_BAD(Trajectory::piecewise_polynomial({1.0}, inf), "coefficients[17]");
  const std::vector<double> t6 = {0, 1, 2, 3, 4, 5};
  const std::vector<Vec3> p6(6, c);
  MANREG_BAD(Trajectory::from_samples({0, 1, 2, 3, 4}, std::vector<Vec3>(5, c)), "times");
  MANREG_BAD(Trajectory::from_samples({0, 1, 2, 2, 4, 5}, p6), "times");
  MANREG_BAD(Trajectory::from_samples({0, 1, 2, nan, 4, 5}, p6), "times[3]");
  MANREG_BAD(Trajectory::from_samples(t6, std::vector<Vec3>(5, c)), "positions");
  std::vector<Vec3> bad = p6;
  bad[2] = Vec3(0, nan, 0);
  MANREG_BAD(Trajectory::from_samples(t6, bad), "positions[2]");
  MANREG_BAD(Trajectory::from_samples(t6, p6, {0, 0, 0}), "yaw");
  MANREG_BAD(Trajectory::from_samples(t6, p6, {0, 0, 0, nan, 0, 0}), "yaw[3]");
#undef MANREG_BAD
}

TEST_CASE("hover: at rest at the point with the heading, finite or periodic") {
  const Vec3 point(0.4, -0.3, -1.2);
  const Trajectory held = Trajectory::hover(point, 0.7, 2.5);
  CHECK_FALSE(held.periodic());
  CHECK(held.duration() == doctest::Approx(2.5));
  const Trajectory forever = Trajectory::hover(point, -0.2);
  CHECK(forever.periodic());
  for (double tau : {0.0, 0.3, 1.7, 2.5, 40.0}) {
    FlatOutput f;
    held.evaluate(tau, f);
    CHECK((f.p - point).norm() < 1e-12);
    CHECK(f.v.norm() + f.a.norm() + f.j.norm() + f.s.norm() < 1e-12);
    CHECK(f.yaw == doctest::Approx(0.7));
    CHECK(f.yaw_rate == 0.0);
    const Vec7 z = forever.state(tau);
    CHECK((z.head<3>() - point).norm() < 1e-12);
    CHECK(z.segment<3>(3).norm() < 1e-12);
    CHECK(z[6] == doctest::Approx(-0.2));
  }
  // flatness: hovering needs the weight and no tilt
  const VehicleParams vehicle;
  const AttitudeCommand u = held.input(vehicle, 1.0);
  CHECK(u.thrust == doctest::Approx(vehicle.mass * vehicle.gravity));
  CHECK(std::abs(u.roll) + std::abs(u.pitch) + std::abs(u.yaw_rate) < 1e-12);
  CHECK_THROWS_AS(Trajectory::hover(Vec3(0, std::nan(""), 0)), std::invalid_argument);
  CHECK_THROWS_AS(Trajectory::hover(point, std::nan("")), std::invalid_argument);
  CHECK_THROWS_AS(Trajectory::hover(point, 0.0, 0.0), std::invalid_argument);
  CHECK_THROWS_AS(Trajectory::hover(point, 0.0, -1.0), std::invalid_argument);
}

// ---------------------------------------------------------------- started late, body rates

namespace {

// x = 0.2 + 0.3 t^3 - 0.05 t^4, y = -0.4 t^2 + 0.1 t^5 / 5, z = -1 + 0.2 t^3, yaw = 0.5 t + 0.2 t^2
// on [0, 2]: jerk, yaw rate and yaw acceleration all nonzero.
Trajectory yawing_polynomial() {
  std::vector<double> c(40, 0.0);
  c[0] = 0.2;
  c[3] = 0.3;
  c[4] = -0.05;
  c[10 + 2] = -0.4;
  c[10 + 5] = 0.02;
  c[20 + 0] = -1.0;
  c[20 + 3] = 0.2;
  c[30 + 1] = 0.5;
  c[30 + 2] = 0.2;
  return Trajectory::piecewise_polynomial({1.2, 0.8}, [&] {
    // The same polynomial cut in two pieces at 1.2 s: the second re-expanded by hand.
    std::vector<double> both(c);
    for (int ch = 0; ch < 4; ++ch)
      for (int k = 0; k < 10; ++k) {
        double fact = 1.0;
        for (int m = 2; m <= k; ++m) fact *= m;
        both.push_back(poly_derivative(c.data() + ch * 10, 1.2, k) / fact);
      }
    return both;
  }());
}

double flat_gap(const FlatOutput& a, const FlatOutput& b) {
  Vec14 x, y;
  x << lower(a);
  y << lower(b);
  const double d = std::max((x - y).cwiseAbs().maxCoeff(), (a.s - b.s).cwiseAbs().maxCoeff());
  return std::max(d, std::abs(a.yaw_accel - b.yaw_accel));
}

// The body rate R^T R' by a central difference of the reference attitude.
Vec3 body_rate_fd(const Trajectory& t, const VehicleParams& vehicle, double tau, double h) {
  auto attitude = [&](double s) {
    const AttitudeCommand u = t.input(vehicle, s);
    return manreg::rotation_from_rpy(u.roll, u.pitch, t.state(s)(6));
  };
  const manreg::Mat3 W =
      attitude(tau).transpose() * (attitude(tau + h) - attitude(tau - h)) / (2 * h);
  return {0.5 * (W(2, 1) - W(1, 2)), 0.5 * (W(0, 2) - W(2, 0)), 0.5 * (W(1, 0) - W(0, 1))};
}

}  // namespace

TEST_CASE("trajectory: starting_at(tau0) is the same curve tau0 later") {
  std::vector<Trajectory> kinds = every_kind();
  kinds.push_back(yawing_polynomial());
  const Trajectory fig = Trajectory::from_crazyswarm_csv(data_file(kFigure8));
  kinds.push_back(
      Trajectory::piecewise_polynomial(fig.piece_durations(), fig.piece_coefficients(), true));
  for (const Trajectory& t : kinds) {
    if (t.kind() == Trajectory::Kind::lemniscate) {
      CHECK_THROWS_WITH_AS(t.starting_at(1.0), doctest::Contains("tau0"), std::invalid_argument);
      continue;
    }
    const double T = t.duration();
    std::vector<double> starts{0.0, 0.37 * T, 0.81 * T};
    if (t.piece_count() > 1) starts.push_back(t.piece_durations()[0]);  // exactly on a break
    if (t.periodic()) starts.push_back(-1.3 * T);
    for (double tau0 : starts) {
      const Trajectory late = t.starting_at(tau0);
      INFO("kind " << static_cast<int>(t.kind()) << ", T " << T << ", tau0 " << tau0);
      CHECK(late.periodic() == t.periodic());
      CHECK(late.duration() == doctest::Approx(t.periodic() ? T : T - tau0).epsilon(1e-12));
      // Off the breaks and the ends: there tau0 + tau may round to the other side, where the
      // snap of a spline or of a curve held at rest jumps.
      const double span = t.periodic() ? 2.5 * T : late.duration();
      for (int i = 0; i < 50; ++i) {
        const double tau = span * (i + 0.377) / 50.0;
        const FlatOutput want = flat(t, tau0 + tau);
        const double scale =
            1.0 + std::max(lower(want).cwiseAbs().maxCoeff(), want.s.cwiseAbs().maxCoeff());
        // The yaw of a periodic curve may differ by whole turns across the wrap.
        FlatOutput got = flat(late, tau);
        got.yaw = want.yaw + manreg::wrap_angle(got.yaw - want.yaw);
        CHECK(flat_gap(got, want) <= 1e-9 * scale);
      }
    }
  }
}

TEST_CASE("trajectory: starting_at re-expands the cut piece into its Taylor coefficients") {
  const Trajectory t = yawing_polynomial();
  const double s0 = 0.45;
  const Trajectory late = t.starting_at(s0);
  REQUIRE(late.piece_count() == 2);
  CHECK(late.piece_durations()[0] == doctest::Approx(1.2 - s0).epsilon(1e-15));
  CHECK(late.piece_durations()[1] == t.piece_durations()[1]);
  for (int ch = 0; ch < 4; ++ch) {
    double fact = 1.0;
    for (int k = 0; k < Trajectory::kCoefficients; ++k) {
      if (k > 1) fact *= k;
      const double taylor = poly_derivative(t.piece_coefficients().data() + ch * 10, s0, k) / fact;
      CHECK(late.piece_coefficients()[ch * 10 + k] == doctest::Approx(taylor).epsilon(1e-13));
      // The uncut piece is copied as it is.
      CHECK(late.piece_coefficients()[40 + ch * 10 + k] ==
            t.piece_coefficients()[40 + ch * 10 + k]);
    }
  }
  // On a break (within 1e-12 relative) the next piece starts, unchanged.
  const Trajectory at_break = t.starting_at(1.2 * (1.0 - 1e-14));
  REQUIRE(at_break.piece_count() == 1);
  CHECK(at_break.piece_coefficients() ==
        std::vector<double>(t.piece_coefficients().begin() + 40, t.piece_coefficients().end()));
}

TEST_CASE("trajectory: starting_at refuses a tau0 a finite maneuver does not reach") {
  const Trajectory t = payload_turn();
  for (double bad : {-0.1, t.duration(), t.duration() + 1.0, std::nan(""),
                     std::numeric_limits<double>::infinity()}) {
    INFO("tau0 " << bad);
    CHECK_THROWS_WITH_AS(t.starting_at(bad), doctest::Contains("tau0 ="), std::invalid_argument);
  }
  const Trajectory loop = Trajectory::circle(Vec3(0, 0, -1), 0.5, 0.5);
  CHECK_THROWS_AS(loop.starting_at(std::numeric_limits<double>::infinity()), std::invalid_argument);
}

TEST_CASE("trajectory: body_rate is the rate of the reference attitude (finite differences)") {
  const VehicleParams vehicle = VehicleParams::crazyflie();
  std::vector<Trajectory> kinds = every_kind();
  kinds.push_back(yawing_polynomial());
  double largest = 0.0;
  for (const Trajectory& t : kinds) {
    std::vector<double> taus;
    if (t.kind() == Trajectory::Kind::piecewise_polynomial) {
      double start = 0.0;  // inside the pieces: the stencil never crosses a joint
      for (double d : t.piece_durations()) {
        for (double frac : {0.21, 0.5, 0.83}) taus.push_back(start + frac * d);
        start += d;
      }
    } else {
      for (int i = 0; i < 9; ++i) taus.push_back(0.05 * t.duration() + 0.1 * t.duration() * i);
    }
    for (double tau : taus) {
      const Vec3 exact = t.body_rate(vehicle, tau);
      const Vec3 fd = body_rate_fd(t, vehicle, tau, 1e-5);
      INFO("kind " << static_cast<int>(t.kind()) << ", tau " << tau << ": exact "
                   << exact.transpose() << ", fd " << fd.transpose());
      CHECK((exact - fd).cwiseAbs().maxCoeff() <= 1e-7 * (1.0 + fd.norm()));
      largest = std::max(largest, exact.norm());
    }
  }
  CHECK(largest > 0.5);  // the cases turn: the comparison is not of zeros
}

TEST_CASE("trajectory: rigid_body_state is on the reference, rates vanish where it rests") {
  const VehicleParams vehicle = VehicleParams::crazyflie();
  const Trajectory t = yawing_polynomial();
  for (double tau : {0.3, 1.0, 1.7}) {
    const manreg::RigidBodyState x = t.rigid_body_state(vehicle, tau);
    const Vec7 z = t.state(tau);
    CHECK((x.p - z.head<3>()).norm() == 0.0);
    CHECK((x.v - z.segment<3>(3)).norm() == 0.0);
    CHECK(manreg::rpy_from_rotation(x.R)(2) == doctest::Approx(z(6)));
    // The thrust direction -R e3 with f = input().thrust gives the reference acceleration.
    const AttitudeCommand u = t.input(vehicle, tau);
    const Vec3 a = vehicle.gravity * Vec3::UnitZ() - (u.thrust / vehicle.mass) * x.R.col(2);
    CHECK((a - flat(t, tau).a).norm() < 1e-10);
    CHECK((x.omega - t.body_rate(vehicle, tau)).norm() == 0.0);
  }
  // Before the start and after the end a finite maneuver holds still.
  CHECK(t.body_rate(vehicle, -1.0).norm() == 0.0);
  CHECK(t.body_rate(vehicle, 5.0).norm() == 0.0);
  // Asking for free fall or more (no thrust): the reference is level, only the yaw turns.
  std::vector<double> fall(40, 0.0);
  fall[20 + 2] = 0.5 * 1.5 * vehicle.gravity;  // a_z = 1.5 g down
  fall[30 + 1] = 0.3;
  const Vec3 w = Trajectory::piecewise_polynomial({1.0}, fall).body_rate(vehicle, 0.5);
  CHECK(w.x() == 0.0);
  CHECK(w.y() == 0.0);
  CHECK(w.z() == doctest::Approx(0.3));
  CHECK(t.body_rate(vehicle, std::nan("")).allFinite());
}
