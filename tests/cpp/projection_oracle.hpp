// A certified dense oracle for pi(z) = argmin_tau ||z - z_d(tau)||_P^2, written for the tests
// alone (it shares no code with the projector): a grid with every knot and its left limit
// inserted, a Lipschitz lower bound of sqrt(cost) on each cell from the trajectory's own speed
// bound (and, without yaw coupling, a curvature bound on each 2 pi branch of the yaw error
// from its acceleration bound), and golden-section refinement, on each branch, of every cell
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
  CertifiedOracle(const manreg::Trajectory& t, const manreg::Mat7& P, int cells) : t_(t), P_(P) {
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
    std::vector<manreg::Vec7> ddz(n);
    manreg::StateJet j;
    for (std::size_t i = 0; i < n; ++i) {
      // Periodic: T itself is the state at 0 (continuous closing), T^- the left limit.
      t_.evaluate_state(tau_[i], j);
      state_[i] = j.z;
      ddz[i] = j.ddz;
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
    curvature_.resize(n - 1);
    jump_.assign(n - 1, false);
    for (std::size_t i = 0; i + 1 < n; ++i) {
      const double w = tau_[i + 1] - tau_[i];
      jump_[i] = std::nextafter(tau_[i], INFINITY) == tau_[i + 1];
      // The speed between the ends: at most the larger end speed plus w times the
      // acceleration there, with a factor 2 of spare on the acceleration.
      lipschitz_[i] =
          std::max(speed_[i], speed_[i + 1]) + 2.0 * w * std::max(accel_[i], accel_[i + 1]) + 1e-12;
      // ||z_d''||_P between the ends: twice the larger end value plus twice their difference.
      const manreg::Vec7 dd = ddz[i + 1] - ddz[i];
      curvature_[i] =
          2.0 * std::max(accel_[i], accel_[i + 1]) + 2.0 * std::sqrt(dd.dot(P_ * dd)) + 1e-12;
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
    const Eigen::Matrix<double, 6, 1> wz = decoupled_
                                               ? Eigen::Matrix<double, 6, 1>(W6_ * z.head<6>())
                                               : Eigen::Matrix<double, 6, 1>::Zero();
    const double turn = 2.0 * manreg::kPi;
    for (std::size_t i = 0; i < n; ++i) {
      e[i] = z(6) - state_[i](6);
      e[i] -= turn * std::nearbyint(e[i] / turn);  // in [-pi, pi] up to rounding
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
    // Without yaw coupling each 2 pi branch m of the yaw error (continued across the cell
    // from its left end) is a smooth cost f_m, and the wrapped cost is min_m f_m with m in
    // {-1, 0, 1} where the yaw moves by less than pi across the cell (|psi_d'| <= L /
    // sqrt(P_psipsi)). Each branch's bound: sqrt(f_m) is L-Lipschitz, and |f_m''| <= 2 (L^2 +
    // |e| A) with |e| <= (sqrt(f_a) + sqrt(f_b) + L w) / 2. Otherwise the Lipschitz bound of
    // the wrapped cost and both end branches. Only cells whose bound is below the best sample
    // are kept (the best only falls).
    struct Open {
      double lb;
      std::size_t cell;
      double center;  // the branch's yaw error at the cell's left end
    };
    std::vector<Open> open;
    const double yaw_weight = P_(6, 6);
    auto bound = [](double ca, double cb, double w, double L, double A) {
      const double da = std::sqrt(ca), db = std::sqrt(cb);
      const double lip = std::max(0.0, 0.5 * (da + db - L * w));
      const double e = 0.5 * (da + db + L * w);
      return std::max(lip * lip, std::min(ca, cb) - 0.25 * (L * L + e * A) * w * w);
    };
    const double cut = best.cost * (1.0 - 1e-13);
    std::vector<double> d(n);
    for (std::size_t i = 0; i < n; ++i) d[i] = std::sqrt(c[i]);
    for (std::size_t i = 0; i + 1 < n; ++i) {
      if (jump_[i] || tau_[i + 1] <= floor) continue;
      const double w = tau_[i + 1] - tau_[i], L = lipschitz_[i];
      // The Lipschitz bound of the wrapped cost first: it holds for every branch's minimum.
      const double lip = std::max(0.0, 0.5 * (d[i] + d[i + 1] - L * w));
      if (!(lip * lip < cut)) continue;
      if (decoupled_ && L * w < manreg::kPi * std::sqrt(yaw_weight)) {
        const double pva = c[i] - yaw_weight * e[i] * e[i];
        const double pvb = c[i + 1] - yaw_weight * e[i + 1] * e[i + 1];
        double step = e[i + 1] - e[i];
        step -= turn * std::nearbyint(step / turn);
        const double eb = e[i] + step;  // branch 0 at the right end
        for (int m = -1; m <= 1; ++m) {
          const double ya = e[i] + m * turn, yb = eb + m * turn;
          const double lb = bound(std::max(pva, 0.0) + yaw_weight * ya * ya,
                                  std::max(pvb, 0.0) + yaw_weight * yb * yb, w, L, curvature_[i]);
          if (lb < cut) open.push_back(Open{lb, i, ya});
        }
        continue;
      }
      open.push_back(Open{lip * lip, i, e[i]});
      open.push_back(Open{lip * lip, i, e[i + 1]});
    }
    std::sort(open.begin(), open.end(), [](const Open& a, const Open& b) { return a.lb < b.lb; });
    std::size_t last_cell = n;
    for (const Open& o : open) {
      if (!(o.lb < best.cost * (1.0 - 1e-13))) break;
      if (o.cell != last_cell) ++best.refined_cells;
      last_cell = o.cell;
      const double a = std::max(tau_[o.cell], floor), b = tau_[o.cell + 1];
      const CertifiedMin m = golden(z, a, b, o.center);
      const double wrapped = cost(z, m.tau);  // the true cost there (<= the branch cost)
      if (wrapped < best.cost) best = CertifiedMin{m.tau, wrapped, best.refined_cells};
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
  std::vector<double> tau_, speed_, accel_, lipschitz_, curvature_, knots_;
  std::vector<char> jump_;
  std::vector<manreg::Vec7> state_;
  bool decoupled_ = false;
  Eigen::Matrix<double, 6, 6> W6_;
  std::vector<Eigen::Matrix<double, 6, 1>> white_;
};

}  // namespace manreg_test
