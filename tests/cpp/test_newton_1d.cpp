// The safeguarded 1-D Newton solver (cpp/control/src/newton_1d.hpp) on functions whose
// minima are known in closed form: smooth minima, a kink, minima outside the bracket, a
// point-to-circle distance.
#include <doctest/doctest.h>

#include <cmath>
#include <functional>

#include "newton_1d.hpp"

using manreg::ProjectionStatus;
using manreg::projection::Extrapolation;
using manreg::projection::newton;
using manreg::projection::NewtonTolerances;
using manreg::projection::Point;
using manreg::projection::Solve;

namespace {

// A cost f with f' and f'': the solver's g = f' / 2 and H = f'' / 2. speed2 is taken as
// 1 + |H| and curvature as speed2 - H, so that H = speed2 - curvature as on a curve.
struct Scalar {
  std::function<double(double)> f, df, ddf;
  void operator()(double tau, Point& p) const {
    p.tau = tau;
    p.cost = f(tau);
    p.g = 0.5 * df(tau);
    p.H = 0.5 * ddf(tau);
    p.speed2 = 1.0 + std::abs(p.H);
    p.curvature = p.speed2 - p.H;
  }
};

const NewtonTolerances kTol{1e-10, 1e-13};

}  // namespace

TEST_CASE("newton_1d: a quartic bowl's minimum from a start far off, inside a wide bracket") {
  // f = (t - 1)^4 + (t - 1)^2: minimum at t = 1, where f'' = 2.
  const Scalar f{[](double t) { return std::pow(t - 1, 4) + (t - 1) * (t - 1); },
                 [](double t) { return 4 * std::pow(t - 1, 3) + 2 * (t - 1); },
                 [](double t) { return 12 * (t - 1) * (t - 1) + 2; }};
  for (double start : {-2.5, 0.0, 0.999, 3.0, 4.9}) {
    const Solve r = newton(f, kTol, start, -3.0, 5.0, false, false, 40);
    CHECK(r.status == ProjectionStatus::converged);
    CHECK(std::abs(r.p.tau - 1.0) <= 1e-10);
    CHECK(r.evaluations == r.iterations + 1);
  }
}

TEST_CASE(
    "newton_1d: a kink (|t - a| added to a parabola) is found by bisection to tau_tolerance") {
  const double a = 1.0 / 3.0;
  const Scalar f{[&](double t) { return (t - a) * (t - a) + 0.2 * std::abs(t - a); },
                 [&](double t) {
                   return 2 * (t - a) + 0.2 * (t > a ? 1.0 : t < a ? -1.0 : 0.0);
                 },
                 [](double) { return 2.0; }};
  for (double start : {-0.9, 0.0, 0.9}) {
    const Solve r = newton(f, kTol, start, -1.0, 1.0, false, false, 80);
    CHECK(r.status == ProjectionStatus::converged);
    CHECK(std::abs(r.p.tau - a) <= 2e-10);
  }
}

TEST_CASE(
    "newton_1d: minima beyond a curve end clamp there (KKT), beyond an open edge, not_converged") {
  const Scalar right{[](double t) { return (t - 2) * (t - 2); },
                     [](double t) { return 2 * (t - 2); }, [](double) { return 2.0; }};
  const Scalar left{[](double t) { return (t + 1) * (t + 1); },
                    [](double t) { return 2 * (t + 1); }, [](double) { return 2.0; }};
  Solve r = newton(right, kTol, 0.5, 0.0, 1.0, true, true, 20);
  CHECK(r.status == ProjectionStatus::clamped_end);
  CHECK(r.p.tau == 1.0);
  r = newton(left, kTol, 0.5, 0.0, 1.0, true, true, 20);
  CHECK(r.status == ProjectionStatus::clamped_start);
  CHECK(r.p.tau == 0.0);
  // The same bracket as a trust region (no curve end): the minimum may lie beyond it.
  r = newton(right, kTol, 0.5, 0.0, 1.0, false, false, 200);
  CHECK(r.status == ProjectionStatus::not_converged);
  CHECK(r.p.tau > 1.0 - 1e-9);
  CHECK(r.p.tau < 1.0);
  // An interior minimum with both ends clamping: no clamp.
  r = newton(right, kTol, 1.0, 0.0, 3.0, true, true, 20);
  CHECK(r.status == ProjectionStatus::converged);
  CHECK(std::abs(r.p.tau - 2.0) <= 1e-12);
}

TEST_CASE("newton_1d: a concave cost runs to the lower curve end, a flat cost stops at once") {
  // f = -(t - 0.4)^2 on [0, 1]: the ends are the candidates, t = 1 the lower one.
  const Scalar cap{[](double t) { return -(t - 0.4) * (t - 0.4); },
                   [](double t) { return -2 * (t - 0.4); }, [](double) { return -2.0; }};
  const Solve r = newton(cap, kTol, 0.6, 0.0, 1.0, true, true, 20);
  CHECK(r.status == ProjectionStatus::clamped_end);
  CHECK(r.p.tau == 1.0);
  const Scalar flat{[](double) { return 3.0; }, [](double) { return 0.0; },
                    [](double) { return 0.0; }};
  const Solve s = newton(flat, kTol, 0.25, 0.0, 1.0, false, false, 20);
  CHECK(s.status == ProjectionStatus::converged);
  CHECK(s.evaluations == 1);
  CHECK(s.p.tau == 0.25);
}

TEST_CASE("newton_1d: the iteration cap reports not_converged with the last point") {
  const Scalar f{[](double t) { return std::pow(t - 1, 4) + (t - 1) * (t - 1); },
                 [](double t) { return 4 * std::pow(t - 1, 3) + 2 * (t - 1); },
                 [](double t) { return 12 * (t - 1) * (t - 1) + 2; }};
  const Solve r = newton(f, kTol, 4.0, -3.0, 5.0, false, false, 1);
  CHECK(r.status == ProjectionStatus::not_converged);
  CHECK(r.iterations == 1);
  CHECK(r.p.cost == doctest::Approx(f.f(r.p.tau)).epsilon(1e-15));
}

TEST_CASE("newton_1d: distance from a point to a circle, the angle of the point (closed form)") {
  // c(t) = R [cos t, sin t]; cost |z - c|^2, minimum at t = atan2(z_y, z_x) for any z != 0.
  const double R = 1.3;
  for (int k = 0; k < 200; ++k) {
    const double angle = -3.0 + 0.03 * k, radius = 0.2 + 0.013 * k;
    const double zx = radius * std::cos(angle), zy = radius * std::sin(angle);
    auto eval = [&](double t, Point& p) {
      const double cx = R * std::cos(t), cy = R * std::sin(t);
      const double dx = -R * std::sin(t), dy = R * std::cos(t);
      const double ex = zx - cx, ey = zy - cy;
      p.tau = t;
      p.cost = ex * ex + ey * ey;
      p.g = -(ex * dx + ey * dy);
      p.speed2 = dx * dx + dy * dy;
      p.curvature = ex * (-cx) + ey * (-cy);
      p.H = p.speed2 - p.curvature;
    };
    for (Extrapolation e :
         {Extrapolation::none, Extrapolation::taylor_model, Extrapolation::evaluated}) {
      const Solve r =
          newton(eval, kTol, angle + 0.3, angle - 0.5, angle + 0.5, false, false, 20, e);
      CHECK(r.status == ProjectionStatus::converged);
      CHECK(std::abs(r.p.tau - angle) <= 1e-9);
      // Reported cost and gradient are those at the returned tau (the Taylor model too).
      Point at;
      eval(r.p.tau, at);
      CHECK(std::abs(r.p.cost - at.cost) <= 1e-14 * (1.0 + at.cost));
      CHECK(std::abs(r.p.g - at.g) <= 1e-12);
      CHECK(std::abs(r.p.cost - (R - radius) * (R - radius)) <= 1e-12);
    }
  }
}
