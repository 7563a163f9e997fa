// The projector's sample table and its scans (cpp/control/src/projection_table.hpp) against
// plain loops over the samples with the cost written straight from P, and the pruning radii
// against the curve sampled densely between the table's samples.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

#include "manreg/gains.hpp"
#include "manreg/projection.hpp"
#include "projection_table.hpp"
#include "test_support.hpp"

using manreg::kPi;
using manreg::Mat7;
using manreg::Projector;
using manreg::ProjectorOptions;
using manreg::Trajectory;
using manreg::Vec3;
using manreg::Vec7;
using manreg::projection::kBlock;
using manreg::projection::Table;

namespace {

double plain_cost(const Mat7& P, const Vec7& z, const Vec7& zd) {
  Vec7 e = z - zd;
  e(6) = std::remainder(e(6), 2.0 * kPi);
  return e.dot(P * e);
}

struct Case {
  std::string name;
  Trajectory trajectory;
};

std::vector<Case> cases() {
  std::vector<Case> out;
  out.push_back({"circle", Trajectory::circle(Vec3(0, 0, -1), 1.0, 1.0, 0.3)});
  out.push_back({"lemniscate", Trajectory::lemniscate(Vec3(0, 0, -1), 1.5, 1.0, 8.0, 3.0)});
  out.push_back({"turn", Trajectory::turn(Vec3(0, 0, -1), 0.0, 1.5, 1.0, 2.0, 2.0, 0.5, 1.0, 0.1)});
  out.push_back(
      {"figure8", Trajectory::from_crazyswarm_csv(
                      manreg_test::data_dir() +
                      "/crazyswarm2__crazyflie_examples__crazyflie_examples__data__figure8.csv")});
  return out;
}

std::vector<Mat7> metrics() {
  std::vector<Mat7> out;
  out.push_back(manreg::lyapunov_metric(manreg::Gains{}).P_z);  // no yaw coupling
  std::mt19937_64 rng(11);
  std::normal_distribution<double> n01;
  Mat7 A = Mat7::Identity();
  for (int i = 0; i < 7; ++i)
    for (int j = 0; j < 7; ++j) A(i, j) += 0.2 * n01(rng);
  out.push_back(A.transpose() * A + 0.5 * Mat7::Identity());  // couples yaw with p, v
  return out;
}

Vec7 random_query(const Trajectory& t, double scale) {
  Vec7 z = t.state(manreg_test::uniform(0.0, t.duration()));
  for (int i = 0; i < 7; ++i) z(i) += scale * manreg_test::uniform(-1.0, 1.0);
  return z;
}

// The sample costs straight from P.
std::vector<double> plain_costs(const Projector& p, const Vec7& z) {
  std::vector<double> c(static_cast<std::size_t>(p.table_size()));
  for (int i = 0; i < p.table_size(); ++i)
    c[static_cast<std::size_t>(i)] =
        plain_cost(p.metric(), z, p.trajectory().state(Table::sample_tau(p, i)));
  return c;
}

bool plain_local_min(const std::vector<double>& c, int i, bool periodic, double tol) {
  const int N = static_cast<int>(c.size());
  const double inf = std::numeric_limits<double>::infinity();
  const double left = i > 0 ? c[static_cast<std::size_t>(i - 1)] : periodic ? c.back() : inf;
  const double right = i + 1 < N ? c[static_cast<std::size_t>(i + 1)] : periodic ? c.front() : inf;
  const double ci = c[static_cast<std::size_t>(i)];
  return ci <= left + tol && ci <= right + tol;
}

}  // namespace

TEST_CASE("projection_table: the SIMD block costs equal the cost from P at every sample") {
  for (const Case& k : cases()) {
    for (const Mat7& P : metrics()) {
      for (int size : {64, 2001}) {
        ProjectorOptions o;
        o.table_size = size;
        const Projector p(k.trajectory, P, o);
        const bool coupled = Table::yaw_coupled(p);
        for (int draw = 0; draw < 10; ++draw) {
          const Vec7 z = random_query(k.trajectory, draw % 2 ? 0.05 : 2.0);
          const std::vector<double> ref = plain_costs(p, z);
          const Table::Query q = Table::prepare(p, z);
          std::vector<double> got(ref.size());
          for (int begin = 0; begin < p.table_size(); begin += kBlock) {
            const int n = std::min(kBlock, p.table_size() - begin);
            if (coupled)
              Table::block_costs<true>(p, q, begin, n, got.data() + begin);
            else
              Table::block_costs<false>(p, q, begin, n, got.data() + begin);
          }
          const double scale = 1.0 + z.dot(P * z);
          for (std::size_t i = 0; i < ref.size(); ++i) {
            CHECK(std::abs(got[i] - ref[i]) <= 1e-12 * scale);
            CHECK(std::abs(Table::sample_cost(p, q, static_cast<int>(i)) - ref[i]) <=
                  1e-12 * scale);
          }
        }
      }
    }
  }
}

TEST_CASE("projection_table: the plain and the pruned scan find the best sample of a plain loop") {
  for (const Case& k : cases()) {
    for (const Mat7& P : metrics()) {
      for (int size : {64, 2000, 20000}) {
        ProjectorOptions o;
        o.table_size = size;
        const Projector p(k.trajectory, P, o);
        const bool coupled = Table::yaw_coupled(p);
        const bool periodic = k.trajectory.periodic();
        for (int draw = 0; draw < 12; ++draw) {
          CAPTURE(k.name);
          CAPTURE(size);
          CAPTURE(draw);
          const Vec7 z = random_query(k.trajectory, draw % 3 == 0   ? 0.01
                                                    : draw % 3 == 1 ? 0.3
                                                                    : 3.0);
          const std::vector<double> ref = plain_costs(p, z);
          const double lo = *std::min_element(ref.begin(), ref.end());
          const double hi = *std::max_element(ref.begin(), ref.end());
          const double tol = 1e-12 * (1.0 + z.dot(P * z));
          const Table::Query q = Table::prepare(p, z);
          for (int pruned = 0; pruned < (coupled ? 1 : 2); ++pruned) {
            Table::Scan scan;
            if (pruned)
              Table::scan_pruned(p, q, 0.0, scan);
            else if (coupled)
              Table::scan<true>(p, q, scan);
            else
              Table::scan<false>(p, q, scan);
            CHECK(std::abs(scan.min_cost - lo) <= tol);
            CHECK(std::abs(ref[static_cast<std::size_t>(scan.argmin)] - lo) <= tol);
            REQUIRE(scan.count >= 1);
            CHECK(std::abs(scan.cand[0].cost - lo) <= tol);
            for (int c = 0; c < scan.count; ++c) {
              CHECK(plain_local_min(ref, scan.cand[c].index, periodic, tol));
              CHECK(std::abs(scan.cand[c].cost -
                             ref[static_cast<std::size_t>(scan.cand[c].index)]) <= tol);
              if (c > 0) CHECK(scan.cand[c - 1].cost <= scan.cand[c].cost);
            }
            // Skipped parts count with a lower bound: the flatness test stays conservative.
            if (pruned)
              CHECK(scan.max_cost <= hi + tol);
            else
              CHECK(std::abs(scan.max_cost - hi) <= tol);
          }
        }
      }
    }
  }
}

TEST_CASE(
    "projection_table: every curve point of a block lies within its radius of the block's anchor "
    "sample") {
  // Dense points between samples (and past the last of a finite maneuver's block), in the
  // whitened lattice distance of a P without yaw coupling: ||W (z_d(t) - z_d(t_b))|| with the
  // yaw difference taken modulo a turn.
  const Mat7 P = metrics()[0];
  const Eigen::LLT<Mat7> llt(P);
  const Mat7 W = llt.matrixU();
  const double s = std::sqrt(P(6, 6));
  for (const Case& k : cases()) {
    for (int size : {64, 2000}) {
      ProjectorOptions o;
      o.table_size = size;
      const Projector p(k.trajectory, P, o);
      REQUIRE(!Table::yaw_coupled(p));
      const std::vector<double>& radii = Table::block_radii(p);
      const int N = p.table_size();
      const int intervals = k.trajectory.periodic() ? N : N - 1;
      const int block = manreg::projection::kPruneBlock;
      for (std::size_t b = 0; b < radii.size(); ++b) {
        const int first = static_cast<int>(b) * block;
        if (first >= intervals) continue;
        const int last = std::min(first + block, intervals);
        const double t0 = Table::sample_tau(p, first);
        const double t1 = last >= N ? k.trajectory.duration() : Table::sample_tau(p, last);
        const Vec7 c0 = k.trajectory.state(Table::sample_tau(p, Table::anchor(p, first, block)));
        double worst = 0.0;
        for (int j = 0; j <= 40 * (last - first); ++j) {
          const double t = t0 + (t1 - t0) * j / (40.0 * (last - first));
          Vec7 d = k.trajectory.state(t) - c0;
          d(6) = std::remainder(d(6), 2.0 * kPi);
          Vec7 w = W * d;
          // The yaw row of W is s e_psi: a turn of yaw moves it by 2 pi s.
          w(6) = std::remainder(w(6), 2.0 * kPi * s);
          worst = std::max(worst, w.norm());
        }
        CAPTURE(k.name);
        CAPTURE(b);
        CHECK(worst <= radii[b] * (1.0 + 1e-9));
      }
    }
  }
}

TEST_CASE("projection_table: min_eigenvalue (Jacobi) equals Eigen's eigensolver") {
  // The compact build's error value for a P that is not positive definite, against
  // Eigen's SelfAdjointEigenSolver on random symmetric matrices: definite, indefinite,
  // singular, with entries over twelve orders of magnitude.
  std::mt19937 rng(20261222);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 400; ++trial) {
    Mat7 A;
    for (int i = 0; i < 7; ++i)
      for (int j = 0; j < 7; ++j) A(i, j) = u(rng);
    Mat7 S = 0.5 * (A + A.transpose());
    if (trial % 4 == 1) S = A * A.transpose();  // positive semidefinite
    if (trial % 4 == 2) {                       // singular: a repeated row and column
      S.row(3) = S.row(1);
      S.col(3) = S.col(1);
    }
    if (trial % 4 == 3) S *= std::pow(10.0, 12.0 * u(rng));
    const Eigen::SelfAdjointEigenSolver<Mat7> eig(S, Eigen::EigenvaluesOnly);
    const double scale = eig.eigenvalues().cwiseAbs().maxCoeff();
    CHECK(std::abs(manreg::projection::min_eigenvalue(S) - eig.eigenvalues().minCoeff()) <=
          1e-13 * scale);
  }
  CHECK(manreg::projection::min_eigenvalue(Mat7::Identity() * 3.0) == 3.0);  // diagonal
}
