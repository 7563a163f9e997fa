#include "manreg/gains.hpp"
#include "require.hpp"

#include <Eigen/Cholesky>
#include <cmath>
#include "manreg/real.hpp"

namespace manreg {
inline namespace MANREG_ABI {

namespace {

[[noreturn]] void reject(const char* field, Real value, const char* why) {
  detail::Message name;
  name << "Gains." << field;
  detail::reject(name.view(), value, why);
}

}  // namespace

void Gains::validate() const { detail::raise_if(check()); }

ConfigError Gains::check() const noexcept {
  detail::Checker c("Gains.");
  const bool integral = has_integral();
  for (int i = 0; i < 3; ++i) {
    c.require(std::isfinite(kp[i]) && kp[i] > 0.0, "kp", i, kp[i], "must be positive (Hurwitz)");
    c.require(std::isfinite(kd[i]) && kd[i] > 0.0, "kd", i, kd[i], "must be positive (Hurwitz)");
    c.require(std::isfinite(ki[i]), "ki", i, ki[i], "must be finite");
    c.require(!(integral && ki[i] <= 0.0), "ki", i, ki[i],
              "with integral action every axis needs ki > 0 (all zero disables it)");
    c.require(!(integral && kp[i] * kd[i] <= ki[i]), "ki", i, ki[i],
              "PID is Hurwitz only when kp * kd > ki");
  }
  c.require(std::isfinite(kpsi) && kpsi > 0.0, "kpsi", kpsi, "must be positive (Hurwitz)");
  return c.result();
}

namespace {

Eigen::Matrix<Real, 2, 2> pd_axis_closed_form(Real kp, Real kd) noexcept {
  Eigen::Matrix<Real, 2, 2> P;
  P(0, 0) = (kd * kd + kp * kp + kp) / (2.0 * kp * kd);
  P(0, 1) = P(1, 0) = 1.0 / (2.0 * kp);
  P(1, 1) = (kp + 1.0) / (2.0 * kp * kd);
  return P;
}

Eigen::Matrix<Real, 3, 3> pid_axis_closed_form(Real kp, Real kd, Real ki) noexcept {
  const Real D = 2.0 * ki * (kp * kd - ki);
  Eigen::Matrix<Real, 3, 3> P;
  P(0, 0) = (kd * kd * ki + kd * ki * ki + kd * kp * kp + ki * ki * ki - ki * kp) / D;
  P(0, 1) = (kd * kd * kp + ki * ki * kp + ki * ki) / D;
  P(0, 2) = 1.0 / (2.0 * ki);
  P(1, 1) = (kd * kd * kd + kd * kd * ki + kd * ki * ki + ki * kp * kp + ki * kp + ki) / D;
  P(1, 2) = (kd * kd + kd * ki + ki * ki) / D;
  P(2, 2) = (kd + ki * kp + ki) / D;
  P(1, 0) = P(0, 1);
  P(2, 0) = P(0, 2);
  P(2, 1) = P(1, 2);
  return P;
}

}  // namespace

Eigen::Matrix<Real, 2, 2> pd_axis_metric(Real kp, Real kd) {
  if (!(kp > 0.0) || !(kd > 0.0) || !std::isfinite(kp) || !std::isfinite(kd))
    reject(kp > 0.0 ? "kd" : "kp", kp > 0.0 ? kd : kp, "must be positive (Hurwitz)");
  return pd_axis_closed_form(kp, kd);
}

Eigen::Matrix<Real, 3, 3> pid_axis_metric(Real kp, Real kd, Real ki) {
  if (!(kp > 0.0) || !std::isfinite(kp)) reject("kp", kp, "must be positive (Hurwitz)");
  if (!(kd > 0.0) || !std::isfinite(kd)) reject("kd", kd, "must be positive (Hurwitz)");
  if (!(ki > 0.0) || !std::isfinite(ki)) reject("ki", ki, "must be positive (Hurwitz)");
  if (!(kp * kd > ki)) reject("ki", ki, "PID is Hurwitz only when kp * kd > ki");
  return pid_axis_closed_form(kp, kd, ki);
}

ConfigError metric_error(const Gains& gains) noexcept {
  const ConfigError bad = gains.check();
  if (!bad.ok()) return bad;
  // Gains that pass check() can still be so extreme (1e300) that P overflows: every entry of
  // P_full is an entry of a per-axis block or P_psipsi, so checking those checks P_full.
  const bool integral = gains.has_integral();
  bool finite = std::isfinite(1.0 / (2.0 * gains.kpsi));
  Mat7 P_z = Mat7::Zero();
  for (int i = 0; i < 3; ++i) {
    const int pi = zi::p + i, vi = zi::v + i;
    Eigen::Matrix<Real, 2, 2> Pee;
    if (integral) {
      const Eigen::Matrix<Real, 3, 3> A =
          pid_axis_closed_form(gains.kp[i], gains.kd[i], gains.ki[i]);
      for (int k = 0; k < 9; ++k) finite = finite && std::isfinite(A.data()[k]);
      Pee << A(1, 1), A(1, 2), A(2, 1), A(2, 2);
      const Eigen::Matrix<Real, 2, 1> b(A(1, 0), A(2, 0));
      finite = finite && Pee.ldlt().solve(b).allFinite();
    } else {
      Pee = pd_axis_closed_form(gains.kp[i], gains.kd[i]);
      finite = finite && Pee.allFinite();
    }
    P_z(pi, pi) = Pee(0, 0);
    P_z(pi, vi) = P_z(vi, pi) = Pee(0, 1);
    P_z(vi, vi) = Pee(1, 1);
  }
  P_z(zi::psi, zi::psi) = 1.0 / (2.0 * gains.kpsi);
  const Eigen::LLT<Mat7> llt(P_z);
  // U = L^T: finite when the factor's lower triangle is (the stored upper one is not U).
  bool factor_finite = finite && llt.info() == Eigen::Success;
  for (int j = 0; j < 7; ++j)
    for (int r = j; r < 7; ++r)
      factor_finite = factor_finite && std::isfinite(P_z(r, j)) && std::isfinite(P_z(j, r)) &&
                      std::isfinite(llt.matrixLLT()(r, j));
  if (factor_finite) return {};
  detail::Message m;
  m << "ControllerConfig.gains: the Lyapunov metric P of kp = [";
  auto vec = [&m](const Vec3& v) { m << v[0] << ' ' << v[1] << ' ' << v[2]; };
  vec(gains.kp);
  m << "], kd = [";
  vec(gains.kd);
  m << "], ki = [";
  vec(gains.ki);
  m << "], kpsi = " << gains.kpsi
    << " is not finite or not positive definite in floating point (gains too extreme)";
  return detail::error_text("ControllerConfig.gains", std::nan(""), m);
}

LyapunovMetric lyapunov_metric(const Gains& gains) {
  gains.validate();
  LyapunovMetric m;
  m.P_z.setZero();
  const bool integral = gains.has_integral();
  const int offset = integral ? 3 : 0;  // eta comes first in P_full
  m.P_full = Eigen::Matrix<Real, Eigen::Dynamic, Eigen::Dynamic>::Zero(7 + offset, 7 + offset);
  for (int i = 0; i < 3; ++i) {
    const int pi = zi::p + i, vi = zi::v + i;
    if (integral) {
      const Eigen::Matrix<Real, 3, 3> A =
          pid_axis_closed_form(gains.kp[i], gains.kd[i], gains.ki[i]);
      const int idx[3] = {i, offset + pi, offset + vi};
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) m.P_full(idx[r], idx[c]) = A(r, c);
      const Eigen::Matrix<Real, 2, 2> Pee = A.bottomRightCorner<2, 2>();
      m.P_z(pi, pi) = Pee(0, 0);
      m.P_z(pi, vi) = m.P_z(vi, pi) = Pee(0, 1);
      m.P_z(vi, vi) = Pee(1, 1);
      // S = Pee^-1 P_e,eta by Cramer's rule (Pee is positive definite: det > 0).
      const Real det = Pee(0, 0) * Pee(1, 1) - Pee(0, 1) * Pee(0, 1);
      const Real b0 = A(1, 0), b1 = A(2, 0);
      m.integral_shift(pi, i) = (Pee(1, 1) * b0 - Pee(0, 1) * b1) / det;
      m.integral_shift(vi, i) = (Pee(0, 0) * b1 - Pee(0, 1) * b0) / det;
    } else {
      const Eigen::Matrix<Real, 2, 2> A = pd_axis_closed_form(gains.kp[i], gains.kd[i]);
      m.P_z(pi, pi) = A(0, 0);
      m.P_z(pi, vi) = m.P_z(vi, pi) = A(0, 1);
      m.P_z(vi, vi) = A(1, 1);
    }
  }
  m.P_z(zi::psi, zi::psi) = 1.0 / (2.0 * gains.kpsi);
  m.P_full(offset + zi::psi, offset + zi::psi) = m.P_z(zi::psi, zi::psi);
  if (!integral) m.P_full = m.P_z;
  if (integral) {
    m.P_eta = m.P_full.topLeftCorner<3, 3>();
    m.P_eta_z = m.P_full.block<3, 7>(0, 3);
  }
  m.W = m.P_z.llt().matrixU();
  return m;
}

}  // namespace MANREG_ABI
}  // namespace manreg
