// The metric P against its defining equation A_c^T P + P A_c = -I, built here from the
// gains independently of the closed forms.
#include <doctest/doctest.h>

#include <Eigen/Eigenvalues>

#include "manreg/gains.hpp"

#include <limits>
#include "test_support.hpp"

using namespace manreg;
using manreg_test::uniform;

namespace {

// Closed-loop error dynamics over the layout of LyapunovMetric::P_full.
Eigen::MatrixXd closed_loop(const Gains& k) {
  const bool integral = k.has_integral();
  const int o = integral ? 3 : 0;
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(7 + o, 7 + o);
  for (int i = 0; i < 3; ++i) {
    const int p = o + i, v = o + 3 + i;
    A(p, v) = 1.0;
    A(v, p) = -k.kp[i];
    A(v, v) = -k.kd[i];
    if (integral) {
      A(i, p) = 1.0;  // eta' = e_p
      A(v, i) = -k.ki[i];
    }
  }
  A(o + 6, o + 6) = -k.kpsi;
  return A;
}

Gains random_gains(bool integral) {
  Gains g;
  for (int i = 0; i < 3; ++i) {
    g.kp[i] = uniform(0.5, 60);
    g.kd[i] = uniform(0.3, 20);
    g.ki[i] = integral ? uniform(0.01, 0.95) * g.kp[i] * g.kd[i] : 0.0;
  }
  g.kpsi = uniform(0.2, 10);
  return g;
}

}  // namespace

TEST_CASE("P solves the Lyapunov equation, is symmetric positive definite (PD and PID)") {
  for (bool integral : {false, true}) {
    for (int n = 0; n < 500; ++n) {
      const Gains k = random_gains(integral);
      const LyapunovMetric m = lyapunov_metric(k);
      const Eigen::MatrixXd A = closed_loop(k);
      const Eigen::MatrixXd& P = m.P_full;
      REQUIRE(P.rows() == A.rows());
      const Eigen::MatrixXd residual =
          A.transpose() * P + P * A + Eigen::MatrixXd::Identity(A.rows(), A.rows());
      CHECK(residual.norm() <= 1e-10 * P.norm());
      CHECK((P - P.transpose()).norm() == 0.0);
      Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(P);
      CHECK(eig.eigenvalues().minCoeff() > 0.0);
      CHECK((m.W.transpose() * m.W - m.P_z).norm() <= 1e-12 * m.P_z.norm());
      CHECK(m.W.isUpperTriangular());
    }
  }
}

TEST_CASE("with PID the shifted projection cost equals the full cost up to a constant in tau") {
  const Gains k = random_gains(true);
  const LyapunovMetric m = lyapunov_metric(k);
  const Eigen::Vector3d eta = manreg_test::uniform3(-1, 1);
  const Vec7 z = Vec7::Random();
  auto full = [&](const Vec7& zd) {
    Eigen::Matrix<double, 10, 1> x;
    x << eta, z - zd;
    return x.dot(m.P_full * x);
  };
  auto shifted = [&](const Vec7& zd) {
    const Vec7 e = z + m.integral_shift * eta - zd;
    return e.dot(m.P_z * e);
  };
  const Vec7 a = Vec7::Random(), b = Vec7::Random();
  CHECK(full(a) - shifted(a) == doctest::Approx(full(b) - shifted(b)).epsilon(1e-10));
}

TEST_CASE("non-Hurwitz gains are rejected with the gain named") {
  Gains g = Gains::crazyflie_pd();
  CHECK_NOTHROW(lyapunov_metric(g));
  g.kp[1] = -1.0;
  CHECK_THROWS_WITH_AS(lyapunov_metric(g), doctest::Contains("kp[1]"), std::invalid_argument);
  g = Gains::crazyflie_pd();
  g.kd[2] = 0.0;
  CHECK_THROWS_WITH_AS(lyapunov_metric(g), doctest::Contains("kd[2]"), std::invalid_argument);
  g = Gains::crazyflie();
  g.ki[0] = g.kp[0] * g.kd[0] * 1.01;  // kp kd < ki: unstable
  CHECK_THROWS_WITH_AS(lyapunov_metric(g), doctest::Contains("ki[0]"), std::invalid_argument);
  g = Gains::crazyflie();
  g.ki[1] = 0.0;  // mixed: an integrator pole at 0
  CHECK_THROWS_WITH_AS(lyapunov_metric(g), doctest::Contains("ki[1]"), std::invalid_argument);
  g = Gains::crazyflie();
  g.kpsi = std::numeric_limits<double>::quiet_NaN();
  CHECK_THROWS_WITH_AS(lyapunov_metric(g), doctest::Contains("kpsi"), std::invalid_argument);
  CHECK_THROWS_AS(pd_axis_metric(1.0, -1.0), std::invalid_argument);
  CHECK_THROWS_AS(pid_axis_metric(1.0, 1.0, 2.0), std::invalid_argument);
}
