// Gains of the linear tracking loop and the Lyapunov metric P they induce.
#pragma once

#include <Eigen/Core>

#include "manreg/config_error.hpp"
#include "manreg/real.hpp"
#include "manreg/types.hpp"

namespace manreg {
inline namespace MANREG_ABI {

// mu_p = a_d - kp (p - p_d) - kd (v - v_d) - ki eta,  mu_psi = psi_d' - kpsi wrap(psi - psi_d).
// Per-axis position gains (NED x, y, z). ki = 0 on every axis means no integral action.
struct Gains {
  // Defaults: the crazyflie-firmware Mellinger position PID (kp_xy 0.4, kd_xy 0.2,
  // ki_xy 0.05, kp_z 1.25, kd_z 0.4, ki_z 0.05 in N/m units, for its mass 0.032 kg),
  // divided by that mass to give acceleration units. Yaw: kpsi = 3 1/s.
  Vec3 kp{12.5, 12.5, 39.0625};
  Vec3 kd{6.25, 6.25, 12.5};
  Vec3 ki{1.5625, 1.5625, 1.5625};
  Real kpsi = 3.0;

  static Gains crazyflie() { return Gains{}; }
  // The same loop without integral action.
  static Gains crazyflie_pd() {
    Gains g;
    g.ki.setZero();
    return g;
  }

  bool has_integral() const noexcept { return (ki.array() != 0.0).any(); }
  // Throws std::invalid_argument naming the gain when the loop is not Hurwitz:
  // PD needs kp, kd > 0; PID needs kp, kd, ki > 0 and kp kd > ki; yaw needs kpsi > 0.
  void validate() const;
  ConfigError check() const noexcept;  // the same check as a value
};

// Per-axis closed forms of P solving A_c^T P + P A_c = -I (design notes).
Eigen::Matrix<Real, 2, 2> pd_axis_metric(Real kp, Real kd);            // state [e, e']
Eigen::Matrix<Real, 3, 3> pid_axis_metric(Real kp, Real kd, Real ki);  // state [int e, e, e']

// The metric used by the projection and its relation to the integrator state.
struct LyapunovMetric {
  // Full P of the error dynamics. PD: over [e_p(3); e_v(3); e_psi]  (7x7).
  // PID: over [eta(3); e_p(3); e_v(3); e_psi] (10x10).
  Eigen::Matrix<Real, Eigen::Dynamic, Eigen::Dynamic> P_full;
  // The block of P on z = [p; v; psi]: the projection minimizes ||z - z_d(tau)||_{P_z}.
  Mat7 P_z = Mat7::Identity();
  // Upper-triangular W with W^T W = P_z (whitening).
  Mat7 W = Mat7::Identity();
  // With integral action the full cost adds 2 eta^T P_eta,z e, which is linear in e:
  // minimizing it over tau is minimizing ||z + S eta - z_d(tau)||_{P_z}.  S = P_z^-1 P_z,eta.
  Eigen::Matrix<Real, 7, 3> integral_shift = Eigen::Matrix<Real, 7, 3>::Zero();
  // Fixed-size blocks of P_full for the integrator (zero without integral action).
  Mat3 P_eta = Mat3::Zero();
  Eigen::Matrix<Real, 3, 7> P_eta_z = Eigen::Matrix<Real, 3, 7>::Zero();
};

// e^T P_z e by axis: lyapunov_metric's P_z couples only an axis's e_p,i with its e_v,i (and
// psi alone), 10 of the dense form's 49 products.
inline Real state_cost(const LyapunovMetric& metric, const Vec7& e) noexcept {
  const Mat7& P = metric.P_z;
  Real V = P(zi::psi, zi::psi) * e[zi::psi] * e[zi::psi];
  for (int i = 0; i < 3; ++i) {
    const Real p = e[zi::p + i], v = e[zi::v + i];
    V += P(zi::p + i, zi::p + i) * p * p + 2.0 * P(zi::p + i, zi::v + i) * p * v +
         P(zi::v + i, zi::v + i) * v * v;
  }
  return V;
}

// Closed forms; throws std::invalid_argument for non-Hurwitz gains.
LyapunovMetric lyapunov_metric(const Gains& gains);
// ok() when lyapunov_metric(gains) is finite and P_z positive definite in floating point
// (gains.check() first, then the metric of gains that are Hurwitz but too extreme).
ConfigError metric_error(const Gains& gains) noexcept;

}  // namespace MANREG_ABI
}  // namespace manreg
