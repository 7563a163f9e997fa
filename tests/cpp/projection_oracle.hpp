// A certified dense oracle for pi(z) = argmin_tau ||z - z_d(tau)||_P^2, written for the tests
// alone (it shares no code with the projector): a grid with every knot and its left limit
// inserted, a Lipschitz lower bound of sqrt(cost) on each cell from the trajectory's own speed
// bound, and golden-section refinement, on both 2 pi branches of the yaw error, of every cell
// whose bound may beat the best point found. For metrics without yaw coupling (the Lyapunov
// metrics): sqrt(cost) is then a distance on R^6 x circle, Lipschitz in tau with ||z_d'||_P.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>
#include <vector>

#include <Eigen/Cholesky>

#include "manreg/projection.hpp"
#include "manreg/trajectory.hpp"

namespace manreg_test {

struct CertifiedMin {
  double tau = 0.0;
  double cost = std::numeric_limits<double>::infinity();
  int refined_cells = 0;
};

class CertifiedOracle {
 public:
  CertifiedOracle(const manreg::Trajectory& t, const manreg::Mat7& P, int cells)
      : t_(t), P_(P) {
    const double T = t.duration();
    periodic_ = t.periodic();
    std::vector<double> taus;
    for (int i = 0; i <= cells; ++i) taus.push_back(i == cells ? T : std::min(T * i / cells, T));
    if (t.kind() == manreg::Trajectory::Kind::piecewise_polynomial) {
      double b = 0.0;
      const auto& d = t.piece_durations();
      for (std::size_t i = 0; i + 1 < d.size(); ++i) {
        b += d[i];
        knots_.push_back(b);
        taus.push_back(b);
        taus.push_back(std::nextafter(b, -INFINITY));
      }
      if (periodic_) taus.push_back(std::nextafter(T, -INFINITY));
    }
    std::sort(taus.begin(), taus.end());
    taus.erase(std::unique(taus.begin(), taus.end()), taus.end());
    tau_ = taus;
    const std::size_t n = tau_.size();
    state_.resize(n);
    speed_.resize(n);
    accel_.resize(n);
    manreg::StateJet j;
    for (std::size_t i = 0; i < n; ++i) {
      // Periodic: T itself is the state at 0 (continuous closing), T^- the left limit.
      t_.evaluate_state(tau_[i], j);
      state_[i] = j.z;
      speed_[i] = std::sqrt(j.dz.dot(P_ * j.dz));
      accel_[i] = std::sqrt(j.ddz.dot(P_ * j.ddz));
    }
    // Without yaw coupling: cost = ||W6 (pv - pv_d)||^2 + P_psipsi e_psi^2, W6 from P's
    // position-velocity block, the samples' W6 pv_d stored once.
    decoupled_ = P_.block<6, 1>(0, 6).isZero(0.0);
    if (decoupled_) {
      const Eigen::Matrix<double, 6, 6> pv = P_.topLeftCorner<6, 6>();
      W6_ = Eigen::LLT<Eigen::Matrix<double, 6, 6>>(pv).matrixU();
      white_.resize(n);
      for (std::size_t i = 0; i < n; ++i) white_[i] = W6_ * state_[i].head<6>();
    }
    // Cell i = [tau_i, tau_i+1]; a cell from a knot's left limit to the knot is a jump.
    lipschitz_.resize(n - 1);
    jump_.assign(n - 1, false);
    for (std::size_t i = 0; i + 1 < n; ++i) {
      const double w = tau_[i + 1] - tau_[i];
      jump_[i] = std::nextafter(tau_[i], INFINITY) == tau_[i + 1];
      // The speed between the ends: at most the larger end speed plus w times the
      // acceleration there, with a factor 2 of spare on the acceleration.
      lipschitz_[i] = std::max(speed_[i], speed_[i + 1]) +
                      2.0 * w * std::max(accel_[i], accel_[i + 1]) + 1e-12;
    }
  }

  double cost(const manreg::Vec7& z, double tau) const {
    manreg::Vec7 e = z - t_.state(tau);
    e(6) = std::remainder(e(6), 2.0 * manreg::kPi);
    return e.dot(P_ * e);
  }

  // Cost with the yaw error taken on the 2 pi branch nearest to `center`.
  double branch_cost(const manreg::Vec7& z, double tau, double center) const {
    manreg::Vec7 e = z - t_.state(tau);
    e(6) = center + std::remainder(e(6) - center, 2.0 * manreg::kPi);
    return e.dot(P_ * e);
  }

  double yaw_error(const manreg::Vec7& z, const manreg::Vec7& zd) const {
    return std::remainder(z(6) - zd(6), 2.0 * manreg::kPi);
  }

  // The minimum over [floor, T] (floor = 0: the whole curve).
  CertifiedMin solve(const manreg::Vec7& z, double floor = 0.0) const {
    const std::size_t n = tau_.size();
    std::vector<double> c(n), e(n);
    CertifiedMin best;
    const Eigen::Matrix<double, 6, 1> wz = decoupled_ ? Eigen::Matrix<double, 6, 1>(W6_ * z.head<6>())
                                                      : Eigen::Matrix<double, 6, 1>::Zero();
    for (std::size_t i = 0; i < n; ++i) {
      e[i] = std::remainder(z(6) - state_[i](6), 2.0 * manreg::kPi);
      if (decoupled_) {
        c[i] = (wz - white_[i]).squaredNorm() + P_(6, 6) * e[i] * e[i];
      } else {
        manreg::Vec7 d = z - state_[i];
        d(6) = e[i];
        c[i] = d.dot(P_ * d);
      }
      if (tau_[i] >= floor && c[i] < best.cost && !(periodic_ && i == n - 1)) {
        best.cost = c[i];
        best.tau = tau_[i];
      }
    }
    if (floor > 0.0) {
      const double cf = cost(z, floor);
      if (cf < best.cost) best = CertifiedMin{floor, cf, 0};
    }
    std::vector<std::pair<double, std::size_t>> open;
    for (std::size_t i = 0; i + 1 < n; ++i) {
      if (jump_[i] || tau_[i + 1] <= floor) continue;
      const double w = tau_[i + 1] - tau_[i];
      const double lb = std::max(0.0, 0.5 * (std::sqrt(c[i]) + std::sqrt(c[i + 1]) - lipschitz_[i] * w));
      open.emplace_back(lb * lb, i);
    }
    std::sort(open.begin(), open.end());
    for (const auto& [lb, i] : open) {
      if (!(lb < best.cost * (1.0 - 1e-13))) break;
      ++best.refined_cells;
      const double a = std::max(tau_[i], floor), b = tau_[i + 1];
      for (double center : {e[i], e[i + 1]}) {
        const CertifiedMin m = golden(z, a, b, center);
        const double wrapped = cost(z, m.tau);  // the true cost there (<= the branch cost)
        if (wrapped < best.cost) best = CertifiedMin{m.tau, wrapped, best.refined_cells};
      }
    }
    return best;
  }

 private:
  CertifiedMin golden(const manreg::Vec7& z, double lo, double hi, double center) const {
    const double r = 0.5 * (std::sqrt(5.0) - 1.0);
    double a = lo, b = hi;
    double x1 = b - r * (b - a), x2 = a + r * (b - a);
    double f1 = branch_cost(z, x1, center), f2 = branch_cost(z, x2, center);
    for (int k = 0; k < 100 && b - a > 1e-15 * (1.0 + std::abs(a)); ++k) {
      if (f1 < f2) {
        b = x2;
        x2 = x1;
        f2 = f1;
        x1 = b - r * (b - a);
        f1 = branch_cost(z, x1, center);
      } else {
        a = x1;
        x1 = x2;
        f1 = f2;
        x2 = a + r * (b - a);
        f2 = branch_cost(z, x2, center);
      }
    }
    CertifiedMin out;
    out.tau = f1 < f2 ? x1 : x2;
    out.cost = std::min(f1, f2);
    for (double end : {lo, hi}) {
      const double f = branch_cost(z, end, center);
      if (f < out.cost) out = CertifiedMin{end, f, 0};
    }
    return out;
  }

  const manreg::Trajectory& t_;
  manreg::Mat7 P_;
  bool periodic_ = false;
  std::vector<double> tau_, speed_, accel_, lipschitz_, knots_;
  std::vector<char> jump_;
  std::vector<manreg::Vec7> state_;
  bool decoupled_ = false;
  Eigen::Matrix<double, 6, 6> W6_;
  std::vector<Eigen::Matrix<double, 6, 1>> white_;
};

}  // namespace manreg_test
