#include "manreg/simulator.hpp"
#include "clones.hpp"
#include "require.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iomanip>
#include <memory>
#include <mutex>
#include <sstream>
#include <stdexcept>

#include <Eigen/Geometry>

#if defined(__GNUC__) && defined(__x86_64__) && !defined(MANREG_NO_CLONES)
#define MANREG_AVX_KERNEL 1
#include <immintrin.h>
#else
#define MANREG_AVX_KERNEL 0
#endif

namespace manreg {

namespace {

using detail::require;

using BodyState = RigidBody::State;

// Inlined into the hot functions, and so into each build of them (clones.hpp).
#if defined(__GNUC__)
#define MANREG_HOT_INLINE inline __attribute__((always_inline))
#define MANREG_LAMBDA_INLINE __attribute__((always_inline))
#else
#define MANREG_HOT_INLINE inline
#define MANREG_LAMBDA_INLINE
#endif

MANREG_HOT_INLINE Mat3 rotation_of(const Vec4& q) noexcept {
  return Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized().toRotationMatrix();
}

// (p, v, R, omega) of the quaternion state.
RigidBodyState full_state(const RigidBody::State& x) noexcept {
  RigidBodyState out;
  out.p = x.p;
  out.v = x.v;
  out.R = rotation_of(x.q);
  out.omega = x.omega;
  return out;
}

// atan2(y, x) as atan(y / x) when x > 0: the same angle, within about an ulp of atan2 (the
// quotient rounds once, atan's condition number |t / ((1 + t^2) atan t)| is below 1), at less
// than half its cost (glibc: 54 instructions against 130). atan2 itself otherwise.
inline double angle_of(double y, double x) noexcept {
  return x > 0.0 ? std::atan(y / x) : std::atan2(y, x);
}

// rpy_from_rotation(R(q)) to about an ulp (angle_of), only the angles asked for: atan/asin are
// most of its
// cost, and the attitude loop needs no yaw, the mocap no roll and pitch. Unused: 0. With
// roll_pitch and trig, also [sin roll, cos roll, sin pitch, cos pitch] from R itself: with
// h = |(R21, R22)| = cos pitch >= 0, sin roll = R21 / h, cos roll = R22 / h, sin pitch = -R20
// (each within a few ulps of sin and cos of the angles; at h = 0, sin and cos themselves).
MANREG_HOT_INLINE Vec3 rpy_of(const Vec4& q, bool roll_pitch, bool yaw, Vec4* trig) noexcept {
  // q is the body's, unit (normalized after every step): no normalization again. Inlined:
  // the unused entries are never computed.
  const Mat3 R = Eigen::Quaterniond(q[0], q[1], q[2], q[3]).toRotationMatrix();
  Vec3 out = Vec3::Zero();
  // All of R that is read is read before atan and asin are called, and trig written: little
  // lives across the calls (no registers saved around them). The same operations as ever.
  const double yaw_y = yaw ? R(1, 0) : 0.0, yaw_x = yaw ? R(0, 0) : 0.0;
  if (roll_pitch) {
    const double r21 = R(2, 1), r22 = R(2, 2);
    const double sp = std::clamp(-R(2, 0), -1.0, 1.0);
    bool trig_written = false;
    if (trig) {
      const double h = std::sqrt(r21 * r21 + r22 * r22);
      if (h > 0.0) {
        const double inv_h = 1.0 / h;
        *trig = Vec4(r21 * inv_h, r22 * inv_h, sp, std::min(h, 1.0));
        trig_written = true;
      }
    }
    out[0] = angle_of(r21, r22);
    out[1] = std::asin(sp);
    if (trig && !trig_written)
      *trig = Vec4(std::sin(out[0]), std::cos(out[0]), sp, std::cos(out[1]));
  }
  if (yaw) out[2] = angle_of(yaw_y, yaw_x);
  return out;
}

// The RK4 state of the rigid body in one vector, so that the stage arithmetic is whole-vector
// (packed) operations: p, v, q = [w, x, y, z], omega, then a zero pad to an even size.
using Packed = Eigen::Matrix<double, 14, 1>;
namespace pk {
constexpr int p = 0, v = 3, q = 6, w = 10, pad = 13;
}

inline Packed pack(const BodyState& x) noexcept {
  Packed s;
  s.segment<3>(pk::p) = x.p;
  s.segment<3>(pk::v) = x.v;
  s.segment<4>(pk::q) = x.q;
  s.segment<3>(pk::w) = x.omega;
  s[pk::pad] = 0.0;
  return s;
}

// Per-coordinate RK4 weights of a step h: the stage offsets h/2 and h and the final h/6. The
// quaternion derivative is stored without its factor 1/2 (packed_rate), so its weights carry
// it; halving is exact, so every product rounds as in the textbook form.
void rk_weights(double h, Packed& half, Packed& full, Packed& sixth) noexcept {
  auto fill = [](Packed& c, double s) {
    c.setConstant(s);
    c.segment<4>(pk::q).setConstant(0.5 * s);
    c[pk::pad] = 0.0;
  };
  fill(half, 0.5 * h);
  fill(full, h);
  fill(sixth, h / 6.0);
}

using sim_detail::RateConstants;

// Derivative of the packed state: p' = v, v' = g e3 + (F - f R e3) / m (R e3 of q / |q|: the
// stages carry slightly non-unit quaternions), 2 q' = q (0, omega), omega' = I^-1 (tau - omega x
// I omega).
MANREG_HOT_INLINE void packed_rate(const RateConstants& c, const Packed& x, double thrust,
                                   const Vec3& torque, const Vec3& force, Packed& k) noexcept {
  const Vec4 q = x.segment<4>(pk::q);
  const double qw = q[0], qx = q[1], qy = q[2], qz = q[3];
  const double a = thrust / q.squaredNorm();  // f / |q|^2: R e3 of q / |q| times f
  const Vec3 fz(2.0 * a * (qx * qz + qw * qy), 2.0 * a * (qy * qz - qw * qx),
                a * (qw * qw - qx * qx - qy * qy + qz * qz));
  k.segment<3>(pk::p) = x.segment<3>(pk::v);
  k.segment<3>(pk::v) = c.gravity * Vec3::UnitZ() + c.inv_mass * (force - fz);
  const Vec3 w = x.segment<3>(pk::w);
  k[pk::q] = -qx * w[0] - qy * w[1] - qz * w[2];
  k[pk::q + 1] = qw * w[0] + qy * w[2] - qz * w[1];
  k[pk::q + 2] = qw * w[1] + qz * w[0] - qx * w[2];
  k[pk::q + 3] = qw * w[2] + qx * w[1] - qy * w[0];
  // omega x I omega as Eigen's cross writes it, spelled out: Eigen's call is not always inlined
  // into the AVX build (clones.hpp).
  const Vec3 u = c.inertia.cwiseProduct(w);
  const Vec3 cross(w[1] * u[2] - w[2] * u[1], w[2] * u[0] - w[0] * u[2], w[0] * u[1] - w[1] * u[0]);
  k.segment<3>(pk::w) = (torque - cross).cwiseProduct(c.inv_inertia);
  k[pk::pad] = 0.0;
}

// One RK4 step of x; rate(x, stage, k) writes the derivative at stage 0..3 (t, t + h/2 twice,
// t + h). The sum k1 + 2 k2 + 2 k3 + k4 accumulates in that order. Then q is renormalized.
template <class Rate>
MANREG_HOT_INLINE void rk4_step(Packed& x, const Packed& half, const Packed& full,
                                const Packed& sixth, Rate&& rate) noexcept {
  Packed k, sum, y;
  rate(x, 0, k);
  sum = k;
  y = x + half.cwiseProduct(k);
  rate(y, 1, k);
  sum += 2.0 * k;
  y = x + half.cwiseProduct(k);
  rate(y, 2, k);
  sum += 2.0 * k;
  y = x + full.cwiseProduct(k);
  rate(y, 3, k);
  x += sixth.cwiseProduct(sum + k);
}

// RK4 of the rigid body when the external force is push - drag v (no wind, or winds alone: no
// term reads p, q or omega). The same arithmetic, operation for operation, as rk4_step over
// packed_rate, in scalars: no stage position (no rate reads p; p' is the stage's v) and
// no pad lane, so it stays in registers. wrench_at(stage) is the [f, tau] of stage 0..3.
struct FreeRate {
  double a[3], q[4], w[3];  // v', 2 q', omega'
};

MANREG_HOT_INLINE void free_rate(const RateConstants& c, const double* v, const double* q,
                                 const double* w, const Vec4& wrench, const Vec3& push, double drag,
                                 FreeRate& k) noexcept {
  const double qw = q[0], qx = q[1], qy = q[2], qz = q[3];
  // |q|^2 summed as Eigen's squaredNorm of a 4-vector of 2-packets: (w^2 + y^2) + (x^2 + z^2).
  const double n2 = (qw * qw + qy * qy) + (qx * qx + qz * qz);
  const double a = wrench[0] / n2;
  const double a2 = 2.0 * a;
  const double fz[3] = {a2 * (qx * qz + qw * qy), a2 * (qy * qz - qw * qx),
                        a * (qw * qw - qx * qx - qy * qy + qz * qz)};
  for (int i = 0; i < 3; ++i) k.a[i] = c.inv_mass * ((push[i] - drag * v[i]) - fz[i]);
  k.a[2] += c.gravity;
  k.q[0] = -qx * w[0] - qy * w[1] - qz * w[2];
  k.q[1] = qw * w[0] + qy * w[2] - qz * w[1];
  k.q[2] = qw * w[1] + qz * w[0] - qx * w[2];
  k.q[3] = qw * w[2] + qx * w[1] - qy * w[0];
  const double u[3] = {c.inertia[0] * w[0], c.inertia[1] * w[1], c.inertia[2] * w[2]};
  const double cross[3] = {w[1] * u[2] - w[2] * u[1], w[2] * u[0] - w[0] * u[2],
                           w[0] * u[1] - w[1] * u[0]};
  for (int i = 0; i < 3; ++i) k.w[i] = (wrench[1 + i] - cross[i]) * c.inv_inertia[i];
}

template <class WrenchAt>
MANREG_HOT_INLINE void rk4_free_step(const RateConstants& c, double h, const Vec3& push,
                                     double drag, BodyState& x, WrenchAt&& wrench_at) noexcept {
  // rk_weights' h/2, h, h/6, halved for q (its rate is 2 q').
  const double half = 0.5 * h, half_q = 0.5 * half, full_q = 0.5 * h;
  const double sixth = h / 6.0, sixth_q = 0.5 * sixth;
  double x_v[3], x_q[4], x_w[3];
  for (int i = 0; i < 3; ++i) x_v[i] = x.v[i], x_w[i] = x.omega[i];
  for (int i = 0; i < 4; ++i) x_q[i] = x.q[i];
  double s_p[3], s_v[3], s_q[4], s_w[3];  // k1 + 2 k2 + 2 k3, in that order
  double y_v[3], y_q[4], y_w[3];
  FreeRate k;
  free_rate(c, x_v, x_q, x_w, wrench_at(0), push, drag, k);
  for (int i = 0; i < 3; ++i) s_p[i] = x_v[i], s_v[i] = k.a[i], s_w[i] = k.w[i];
  for (int i = 0; i < 4; ++i) s_q[i] = k.q[i];
  auto stage_point = [&](double hv, double hq) MANREG_LAMBDA_INLINE {
    for (int i = 0; i < 3; ++i) y_v[i] = x_v[i] + hv * k.a[i], y_w[i] = x_w[i] + hv * k.w[i];
    for (int i = 0; i < 4; ++i) y_q[i] = x_q[i] + hq * k.q[i];
  };
  auto accumulate = [&]() MANREG_LAMBDA_INLINE {
    for (int i = 0; i < 3; ++i) {
      s_p[i] += 2.0 * y_v[i];
      s_v[i] += 2.0 * k.a[i];
      s_w[i] += 2.0 * k.w[i];
    }
    for (int i = 0; i < 4; ++i) s_q[i] += 2.0 * k.q[i];
  };
  stage_point(half, half_q);
  free_rate(c, y_v, y_q, y_w, wrench_at(1), push, drag, k);
  accumulate();
  stage_point(half, half_q);
  free_rate(c, y_v, y_q, y_w, wrench_at(2), push, drag, k);
  accumulate();
  stage_point(h, full_q);
  free_rate(c, y_v, y_q, y_w, wrench_at(3), push, drag, k);
  for (int i = 0; i < 3; ++i) {
    x.p[i] += sixth * (s_p[i] + y_v[i]);
    x.v[i] = x_v[i] + sixth * (s_v[i] + k.a[i]);
    x.omega[i] = x_w[i] + sixth * (s_w[i] + k.w[i]);
  }
  for (int i = 0; i < 4; ++i) x_q[i] += sixth_q * (s_q[i] + k.q[i]);
  const double n2 = (x_q[0] * x_q[0] + x_q[2] * x_q[2]) + (x_q[1] * x_q[1] + x_q[3] * x_q[3]);
  const double scale = n2 > 0.0 ? 1.0 / std::sqrt(n2) : 1.0;  // as unpack: a zero q stays zero
  for (int i = 0; i < 4; ++i) x.q[i] = x_q[i] * scale;
}

#if MANREG_AVX_KERNEL
// rk4_free_step in 4-lane AVX vectors v = (v, 0), q, w = (omega, 0) for the stage points, the
// sums and the update (3 operations where the scalar code has 10), the rates' products in
// scalars as free_rate writes them. Every lane runs free_rate's and rk4_free_step's operations
// in their order (y + y for 2 y; -0 added to the lanes without gravity, which leaves every
// value as it is): the same numbers, bit for bit, as rk4_free_step (test_simulator.cpp).
// (Functions, not lambdas: a lambda does not inherit the target attribute.)
#define MANREG_AVX_INLINE inline __attribute__((target("avx"), always_inline))

struct AvxConstants {
  __m256i three;  // the lanes of a Vec3
  __m256d gravity, inv_mass, drag, push, inv_inertia;
  double i0, i1, i2;
};

struct AvxStage {
  alignas(32) double q[4];  // the stage's q and omega as scalars for the products
  alignas(32) double w[4];
  __m256d ka, kq, kw;  // v', 2 q', omega'
};

MANREG_AVX_INLINE double avx_squared_norm(__m256d q) noexcept {  // (q0^2 + q2^2) + (q1^2 + q3^2)
  const __m256d qq = _mm256_mul_pd(q, q);
  const __m128d pair = _mm_add_pd(_mm256_castpd256_pd128(qq), _mm256_extractf128_pd(qq, 1));
  return _mm_cvtsd_f64(_mm_add_sd(pair, _mm_unpackhi_pd(pair, pair)));
}

// free_rate at (v, q, omega), q and omega also in s.q, s.w.
MANREG_AVX_INLINE void avx_rate(const AvxConstants& c, __m256d v, __m256d q, const Vec4& f,
                                AvxStage& s) noexcept {
  const double qw = s.q[0], qx = s.q[1], qy = s.q[2], qz = s.q[3];
  const double n2 = avx_squared_norm(q);  // (w^2 + y^2) + (x^2 + z^2), as free_rate
  const double a = f[0] / n2;
  const double a2 = 2.0 * a;
  const __m256d fz = _mm256_set_pd(0.0, a * (qw * qw - qx * qx - qy * qy + qz * qz),
                                   a2 * (qy * qz - qw * qx), a2 * (qx * qz + qw * qy));
  s.ka = _mm256_add_pd(
      _mm256_mul_pd(c.inv_mass, _mm256_sub_pd(_mm256_sub_pd(c.push, _mm256_mul_pd(c.drag, v)), fz)),
      c.gravity);
  const double w0 = s.w[0], w1 = s.w[1], w2 = s.w[2];
  s.kq = _mm256_set_pd(qw * w2 + qx * w1 - qy * w0, qw * w1 + qz * w0 - qx * w2,
                       qw * w0 + qy * w2 - qz * w1, -qx * w0 - qy * w1 - qz * w2);
  const double u0 = c.i0 * w0, u1 = c.i1 * w1, u2 = c.i2 * w2;
  const __m256d cross = _mm256_set_pd(0.0, w0 * u1 - w1 * u0, w2 * u0 - w0 * u2, w1 * u2 - w2 * u1);
  const __m256d tau = _mm256_set_pd(0.0, f[3], f[2], f[1]);
  s.kw = _mm256_mul_pd(_mm256_sub_pd(tau, cross), c.inv_inertia);
}

__attribute__((target("avx"), noinline)) void rk4_free_step_avx(
    const RateConstants& rc, double h, const Vec3& push, double drag, BodyState& x,
    const Vec4* const* wrench) noexcept {
  AvxConstants c;
  c.three = _mm256_set_epi64x(0, -1, -1, -1);
  c.gravity = _mm256_set_pd(-0.0, rc.gravity, -0.0, -0.0);
  c.inv_mass = _mm256_set1_pd(rc.inv_mass);
  c.drag = _mm256_set1_pd(drag);
  c.push = _mm256_maskload_pd(push.data(), c.three);
  c.inv_inertia = _mm256_maskload_pd(rc.inv_inertia.data(), c.three);
  c.i0 = rc.inertia[0], c.i1 = rc.inertia[1], c.i2 = rc.inertia[2];
  const double half = 0.5 * h, half_q = 0.5 * half, full_q = 0.5 * h;
  const double sixth = h / 6.0, sixth_q = 0.5 * sixth;
  const __m256d xv = _mm256_maskload_pd(x.v.data(), c.three);
  const __m256d xq = _mm256_loadu_pd(x.q.data());
  const __m256d xw = _mm256_maskload_pd(x.omega.data(), c.three);
  AvxStage s;
  _mm256_store_pd(s.q, xq);
  _mm256_store_pd(s.w, xw);
  avx_rate(c, xv, xq, *wrench[0], s);
  __m256d sp = xv, sv = s.ka, sw = s.kw, sq = s.kq;  // k1 + 2 k2 + 2 k3, in that order
  __m256d yv = xv;
  for (int stage = 1; stage <= 3; ++stage) {
    const __m256d hv = _mm256_set1_pd(stage == 3 ? h : half);
    const __m256d hq = _mm256_set1_pd(stage == 3 ? full_q : half_q);
    yv = _mm256_add_pd(xv, _mm256_mul_pd(hv, s.ka));
    const __m256d yw = _mm256_add_pd(xw, _mm256_mul_pd(hv, s.kw));
    const __m256d yq = _mm256_add_pd(xq, _mm256_mul_pd(hq, s.kq));
    _mm256_store_pd(s.q, yq);
    _mm256_store_pd(s.w, yw);
    avx_rate(c, yv, yq, *wrench[stage], s);
    if (stage < 3) {
      sp = _mm256_add_pd(sp, _mm256_add_pd(yv, yv));
      sv = _mm256_add_pd(sv, _mm256_add_pd(s.ka, s.ka));
      sw = _mm256_add_pd(sw, _mm256_add_pd(s.kw, s.kw));
      sq = _mm256_add_pd(sq, _mm256_add_pd(s.kq, s.kq));
    }
  }
  const __m256d s6 = _mm256_set1_pd(sixth);
  const __m256d xp = _mm256_maskload_pd(x.p.data(), c.three);
  _mm256_maskstore_pd(x.p.data(), c.three,
                      _mm256_add_pd(xp, _mm256_mul_pd(s6, _mm256_add_pd(sp, yv))));
  _mm256_maskstore_pd(x.v.data(), c.three,
                      _mm256_add_pd(xv, _mm256_mul_pd(s6, _mm256_add_pd(sv, s.ka))));
  _mm256_maskstore_pd(x.omega.data(), c.three,
                      _mm256_add_pd(xw, _mm256_mul_pd(s6, _mm256_add_pd(sw, s.kw))));
  const __m256d q =
      _mm256_add_pd(xq, _mm256_mul_pd(_mm256_set1_pd(sixth_q), _mm256_add_pd(sq, s.kq)));
  const double n2 = avx_squared_norm(q);
  const double scale = n2 > 0.0 ? 1.0 / std::sqrt(n2) : 1.0;  // as unpack: a zero q stays zero
  _mm256_storeu_pd(x.q.data(), _mm256_mul_pd(q, _mm256_set1_pd(scale)));
}

// Whether this CPU (and OS) runs AVX: checked once, at load time.
const bool kHasAvx = (__builtin_cpu_init(), __builtin_cpu_supports("avx") != 0);
#endif

// rk4_free_step with the stages' wrenches, in AVX where the CPU has it (the same numbers).
inline void free_step(const RateConstants& c, double h, const Vec3& push, double drag, BodyState& x,
                      const Vec4* const* wrench) noexcept {
#if MANREG_AVX_KERNEL
  if (kHasAvx) {
    rk4_free_step_avx(c, h, push, drag, x, wrench);
    return;
  }
#endif
  rk4_free_step(c, h, push, drag, x,
                [&](int stage) MANREG_LAMBDA_INLINE -> const Vec4& { return *wrench[stage]; });
}

inline void unpack(const Packed& s, BodyState& x) noexcept {
  x.p = s.segment<3>(pk::p);
  x.v = s.segment<3>(pk::v);
  x.q = s.segment<4>(pk::q);
  const double n2 = x.q.squaredNorm();  // as normalize(): a zero q stays zero
  if (n2 > 0.0) x.q *= 1.0 / std::sqrt(n2);
  x.omega = s.segment<3>(pk::w);
}

Vec4 quaternion_from_rotation(const Mat3& R) {
  const Eigen::Quaterniond q(R);
  Vec4 out(q.w(), q.x(), q.y(), q.z());
  out.normalize();
  if (out[0] < 0.0) out = -out;
  return out;
}

void check_state(const RigidBodyState& x) {
  auto finite3 = [](const Vec3& a, const char* name) {
    for (int i = 0; i < 3; ++i)
      require(std::isfinite(a[i]), std::string("initial_state.") + name, a[i], "must be finite");
  };
  finite3(x.p, "p");
  finite3(x.v, "v");
  finite3(x.omega, "omega");
  require(x.R.allFinite(), "initial_state.R", x.R.sum(), "must be finite");
  const double orthogonality = (x.R.transpose() * x.R - Mat3::Identity()).cwiseAbs().maxCoeff();
  require(orthogonality <= 1e-6, "initial_state.R (max |R^T R - I|)", orthogonality,
          "not a rotation matrix");
  require(x.R.determinant() > 0.0, "initial_state.R (det)", x.R.determinant(),
          "not a rotation matrix");
}

}  // namespace

// ---------------------------------------------------------------------------------------------

void sim_detail::free_rk4_scalar(const RateConstants& c, double h, const Vec3& push, double drag,
                                 const Vec4 (&wrench)[3], RigidBody::State& body) noexcept {
  const Vec4* stages[4] = {&wrench[0], &wrench[1], &wrench[1], &wrench[2]};
  rk4_free_step(c, h, push, drag, body,
                [&](int stage) MANREG_LAMBDA_INLINE -> const Vec4& { return *stages[stage]; });
}

bool sim_detail::free_rk4_avx(const RateConstants& c, double h, const Vec3& push, double drag,
                              const Vec4 (&wrench)[3], RigidBody::State& body) noexcept {
#if MANREG_AVX_KERNEL
  if (!kHasAvx) return false;
  const Vec4* stages[4] = {&wrench[0], &wrench[1], &wrench[1], &wrench[2]};
  rk4_free_step_avx(c, h, push, drag, body, stages);
  return true;
#else
  (void)c, (void)h, (void)push, (void)drag, (void)wrench, (void)body;
  return false;
#endif
}

RigidBody::RigidBody(const VehicleParams& vehicle) : vehicle_(vehicle) { vehicle_.validate(); }

void RigidBody::set_state(const RigidBodyState& x) {
  check_state(x);
  x_.p = x.p;
  x_.v = x.v;
  x_.q = quaternion_from_rotation(x.R);
  x_.omega = x.omega;
}

RigidBodyState RigidBody::state() const noexcept { return full_state(x_); }

void RigidBody::step(double dt, double thrust, const Vec3& torque,
                     const Vec3& external_force) noexcept {
  const RateConstants c(vehicle_);
  const Vec4 wrench(thrust, torque[0], torque[1], torque[2]);
  rk4_free_step(c, dt, external_force, 0.0, x_, [&](int) -> const Vec4& { return wrench; });
}

Vec3 RigidBody::angular_momentum() const noexcept {
  return rotation_of(x_.q) * vehicle_.inertia.cwiseProduct(x_.omega);
}

double RigidBody::rotational_energy() const noexcept {
  return 0.5 * x_.omega.dot(vehicle_.inertia.cwiseProduct(x_.omega));
}

// ---------------------------------------------------------------------------------------------

namespace {
const SimulatorConfig& validated(const SimulatorConfig& c) {
  c.validate();
  return c;
}
VehicleParams validated(const VehicleParams& v) {
  v.validate();
  return v;
}
// The hover phase: the maneuver's law and configuration on a hover at p_d(0) (level, yaw
// psi_d(0)) by the clock. The clock reads no table: the projector's is the smallest.
std::shared_ptr<const ManeuverModel> build_hover_model(const ManeuverModel& maneuver) {
  ControllerConfig config = maneuver.config();
  config.time_source = TimeSource::clock;
  config.projector.table_size = 8;
  const Vec7 z0 = maneuver.trajectory().state(0.0);
  return ManeuverModel::make(Trajectory::hover(z0.segment<3>(zi::p), z0[zi::psi]), config);
}

// Building a projector costs milliseconds even on a hover: the simulators of one maneuver
// model (a batch of flights copying one prototype controller) share one hover model.
std::shared_ptr<const ManeuverModel> hover_model(
    const std::shared_ptr<const ManeuverModel>& maneuver) {
  struct Entry {
    std::weak_ptr<const ManeuverModel> maneuver;
    std::shared_ptr<const ManeuverModel> hover;
  };
  static std::mutex mutex;
  static std::vector<Entry> cache;
  {
    const std::lock_guard<std::mutex> lock(mutex);
    cache.erase(std::remove_if(cache.begin(), cache.end(),
                               [](const Entry& e) { return e.maneuver.expired(); }),
                cache.end());
    for (const Entry& e : cache)
      if (e.maneuver.lock() == maneuver) return e.hover;
  }
  std::shared_ptr<const ManeuverModel> hover = build_hover_model(*maneuver);  // may throw
  const std::lock_guard<std::mutex> lock(mutex);
  cache.push_back({maneuver, hover});
  return hover;
}
}  // namespace

Simulator::Simulator(Trajectory trajectory, const ControllerConfig& controller_config,
                     const SimulatorConfig& config, const std::vector<Disturbance>& disturbances,
                     const std::optional<VehicleParams>& true_vehicle)
    // (validated(config), ...): the simulator's configuration is checked before the controller's.
    : Simulator(Controller((validated(config), std::move(trajectory)), controller_config), config,
                disturbances, true_vehicle) {}

Simulator::Simulator(Controller controller, const SimulatorConfig& config,
                     const std::vector<Disturbance>& disturbances,
                     const std::optional<VehicleParams>& true_vehicle)
    : config_(validated(config)),
      controller_(std::move(controller)),
      hover_(hover_model(controller_.shared_model())),
      nominal_(controller_.config().vehicle),
      true_vehicle_(validated(true_vehicle.value_or(controller_.config().vehicle))),
      attitude_(nominal_, config_.attitude_gains, config_.attitude_rate),
      onboard_mixer_(nominal_),
      true_mixer_(true_vehicle_),
      disturbances_(disturbances, true_vehicle_, 1.0 / config_.physics_rate) {
  if (!config_.rotor_drag) disturbances_.default_wind_drag(kIsotropicWindDrag);
  dt_ = 1.0 / config_.physics_rate;
  attitude_every_ = config_.physics_per_attitude();
  controller_every_ = config_.physics_per_controller();
  log_every_ = config_.log_decimation;
  if (config_.motor_time_constant > 0.0) {
    motor_decay_half_ = std::exp(-0.5 * dt_ / config_.motor_time_constant);
    motor_decay_full_ = std::exp(-dt_ / config_.motor_time_constant);
  }
  cos_max_tilt_ = std::cos(config_.max_tilt_crash);
  const Vec3& bias = disturbances_.attitude_bias();
  bias_trig_ = Vec4(std::sin(bias[0]), std::cos(bias[0]), std::sin(bias[1]), std::cos(bias[1]));
  // Strictly inside: sqrt(x) <= sqrt(max2) < max, so the norm is needed only beyond.
  max_distance2_ = config_.max_distance * config_.max_distance * (1.0 - 1e-10);
  max_speed2_ = config_.max_speed * config_.max_speed * (1.0 - 1e-10);
  has_disturbance_state_ =
      disturbances_.hold_count() + disturbances_.payload_count() + disturbances_.wind_count() > 0;
  has_step_state_ = disturbances_.hold_count() + disturbances_.payload_count() > 0;
  has_attitude_bias_ =
      disturbances_.attitude_bias()[0] != 0.0 || disturbances_.attitude_bias()[1] != 0.0;
  rk_weights(dt_, rk_half_, rk_full_, rk_sixth_);
  true_vehicle_.mass *= disturbances_.mass_scale();
  rate_ = RateConstants(true_vehicle_);
  delay_line_.assign(static_cast<std::size_t>(config_.latency_steps() + 1), Vec7::Zero());
  reset();
}

void Simulator::reset() {
  RigidBodyState x;
  const Vec7 z0 = hover_.trajectory().state(0.0);  // p_d(0), at rest, yaw psi_d(0)
  x.p = z0.segment<3>(zi::p);
  x.R = rotation_from_rpy(0.0, 0.0, z0[zi::psi]);
  reset(x);
}

// The maneuver's outer loop (set_outer_controller's, else the simulator's own) at its start.
void Simulator::reset_maneuver_controller() noexcept {
  if (outer_ != nullptr)
    outer_->reset(config_.controller_start);
  else
    controller_.reset(config_.controller_start);
}

void Simulator::reset(const RigidBodyState& initial) {
  check_state(initial);
  disturbances_.reset(initial.p, boxes_);  // may throw; changes nothing then
  body_.p = initial.p;
  body_.v = initial.v;
  body_.q = quaternion_from_rotation(initial.R);
  body_.omega = initial.omega;

  const double trim = true_vehicle_.hover_thrust() / (4.0 * disturbances_.thrust_scale());
  motor_state_.setConstant(
      std::clamp(trim, true_vehicle_.motor_thrust_min, true_vehicle_.motor_thrust_max));
  motor_target_ = motor_state_;
  target_wrench_ = true_mixer_.wrench_from_forces(disturbances_.thrust_scale() * motor_target_);
  motor_force_ = disturbances_.thrust_scale() * motor_state_;
  motor_saturated_ = false;

  attitude_.reset();
  reset_maneuver_controller();
  maneuver_started_ = false;
  hover_.reset(0.0);
  control_ = ControlOutput{};
  control_.command = AttitudeCommand{nominal_.hover_thrust(), 0.0, 0.0, 0.0};
  attitude_out_ = AttitudeOutput{};
  mixer_out_ = MixerOutput{};

  const Vec3 rpy = rpy_from_rotation(initial.R);
  Vec7 z;
  z << body_.p, body_.v, wrap_angle(rpy[2] + disturbances_.attitude_bias()[2]);
  std::fill(delay_line_.begin(), delay_line_.end(), z);
  noise_.reseed(config_.seed);
  step_count_ = 0;
  attitude_phase_ = controller_phase_ = log_phase_ = 0;
  delay_slot_ = 0;
  crash_reason_ = CrashReason::none;
  crash_time_ = std::numeric_limits<double>::quiet_NaN();
  stopped_ = false;
}

RigidBodyState Simulator::state() const noexcept { return full_state(body_); }

MANREG_AVX_CLONES void Simulator::measure_and_control(bool log_now) noexcept {
  const double t = time();
  const bool control_now = controller_phase_ == 0;
  const bool attitude_now = attitude_phase_ == 0;
  const Vec3& bias = disturbances_.attitude_bias();
  const std::size_t n = delay_line_.size();

  // Mocap: with latency z enters the delay line every step and the outer loop reads the one
  // latency_steps old; without, only the outer loop's steps need it. The yaw is only for z and
  // the log, roll and pitch only for the attitude loop and the log.
  const bool need_z = control_now || n > 1;
  Vec4 trig;  // of the true roll and pitch (attitude steps)
  if (attitude_now || need_z || log_now) {
    rpy_ =
        rpy_of(body_.q, attitude_now || log_now, need_z || log_now, attitude_now ? &trig : nullptr);
    if (need_z) delay_line_[delay_slot_] << body_.p, body_.v, wrap_angle(rpy_[2] + bias[2]);
  }

  if (control_now) {
    Vec7 z = delay_line_[delay_slot_ + 1 == n ? 0 : delay_slot_ + 1];
    if (config_.position_noise > 0.0)
      for (int i = 0; i < 3; ++i) z[zi::p + i] += config_.position_noise * noise_.normal();
    if (config_.velocity_noise > 0.0)
      for (int i = 0; i < 3; ++i) z[zi::v + i] += config_.velocity_noise * noise_.normal();
    if (config_.attitude_noise > 0.0)
      z[zi::psi] = wrap_angle(z[zi::psi] + config_.attitude_noise * noise_.normal());

    // Half a physics step of slack so that controller_start = k dt switches at step k.
    if (t + 0.5 * dt_ < config_.controller_start) {
      hover_.step(t, z, control_);
      control_.tau = control_.projection.tau =
          0.0;  // the maneuver's tau starts at controller_start
    } else {
      if (!maneuver_started_) {
        reset_maneuver_controller();
        maneuver_started_ = true;
      }
      if (outer_ != nullptr)
        outer_->step(t, z, control_);
      else
        controller_.step(t, z, control_);
    }
  }

  if (attitude_now) {
    // rpy_[2] may be the unused 0: the loop reads roll and pitch (and checks all finite).
    // The measured angles are the true ones plus the bias: sin(a + b) = sa cb + ca sb, etc.
    Vec4 measured = trig;
    if (has_attitude_bias_) {
      const Vec4& b = bias_trig_;
      measured = Vec4(trig[0] * b[1] + trig[1] * b[0], trig[1] * b[1] - trig[0] * b[0],
                      trig[2] * b[3] + trig[3] * b[2], trig[3] * b[3] - trig[2] * b[2]);
    }
    attitude_.step(rpy_ + bias, measured, body_.omega, control_.command, attitude_out_);
    // mixer_out_.wrench is never read: the true wrench comes from the clipped targets.
    onboard_mixer_.mix_forces(attitude_out_.thrust, attitude_out_.torque, mixer_out_);
    motor_target_ = mixer_out_.forces.cwiseMax(true_vehicle_.motor_thrust_min)
                        .cwiseMin(true_vehicle_.motor_thrust_max);
    motor_saturated_ = mixer_out_.saturated() || motor_target_ != mixer_out_.forces;
    if (motor_decay_full_ == 0.0) {  // no lag: the motors are at the target (it changes only here)
      motor_state_ = motor_target_;
      target_wrench_ = true_mixer_.wrench_from_forces(disturbances_.thrust_scale() * motor_target_);
    }
  }
}

inline bool Simulator::disturbed() const noexcept {
  if (!has_disturbance_state_) return false;
  if (disturbances_.payload_count() > 0 || disturbances_.wind_count() > 0) return true;
  for (int i = 0; i < disturbances_.hold_count(); ++i)
    if (disturbances_.hold_active(i)) return true;
  return false;
}

// Inlined into integrate's builds (one call per RK4 stage).
MANREG_HOT_INLINE void Simulator::add_rotor_drag(const Packed& y, Vec3& force) const noexcept {
  const Mat3 R = rotation_of(y.segment<4>(pk::q));
  const Vec3 body_air = R.transpose() * (y.segment<3>(pk::v) - air_velocity_);
  force.noalias() -= R * rotor_drag_.cwiseProduct(body_air);
}

MANREG_AVX_CLONES MANREG_FLATTEN void Simulator::integrate(bool with_disturbances) noexcept {
  const double h = dt_;
  const double scale = disturbances_.thrust_scale();
  // One wrench per distinct motor vector: without lag the four stages share the target's.
  const Vec4* start = &target_wrench_;
  const Vec4* mid = start;
  const Vec4* end = start;
  Vec4 lag_wrench[3];  // at t, t + h/2, t + h
  Vec4 motors_end = motor_target_;
  if (motor_decay_full_ != 0.0) {  // f(s) = target + (f0 - target) exp(-s / T)
    const Vec4 motors_mid = motor_target_ + motor_decay_half_ * (motor_state_ - motor_target_);
    motors_end = motor_target_ + motor_decay_full_ * (motor_state_ - motor_target_);
    lag_wrench[0] = true_mixer_.wrench_from_forces(scale * motor_state_);
    lag_wrench[1] = true_mixer_.wrench_from_forces(scale * motors_mid);
    lag_wrench[2] = true_mixer_.wrench_from_forces(scale * motors_end);
    start = &lag_wrench[0];
    mid = &lag_wrench[1];
    end = &lag_wrench[2];
  }
  motor_state_ = motors_end;

  const Vec4* wrench[4] = {start, mid, mid, end};
  const bool drag = config_.rotor_drag;
  if (drag) {
    // D over the step from the rotor speeds at its start (f_i = k_eta w_i^2).
    double rotor_speed_sum = 0.0;
    for (int i = 0; i < 4; ++i)
      rotor_speed_sum +=
          std::sqrt(std::max(motor_force_[i], 0.0) / true_vehicle_.thrust_coefficient);
    rotor_drag_ = rotor_speed_sum * true_vehicle_.rotor_drag;
    air_velocity_.setZero();
    for (int i = 0; i < disturbances_.wind_count(); ++i)
      air_velocity_ += disturbances_.air_velocity(i);
  }
  if (!with_disturbances && !drag) {
    free_step(rate_, h, Vec3::Zero(), 0.0, body_, wrench);
    return;
  }
  if (!drag && disturbances_.payload_count() == 0 && !disturbances_.any_hold_active()) {
    Vec3 push;
    double wind_drag;
    disturbances_.wind_force_terms(push, wind_drag);
    free_step(rate_, h, push, wind_drag, body_, wrench);
    return;
  }
  Packed x = pack(body_);
  if (!with_disturbances) {
    rk4_step(x, rk_half_, rk_full_, rk_sixth_,
             [&](const Packed& y, int stage, Packed& k) MANREG_LAMBDA_INLINE {
               Vec3 force = Vec3::Zero();
               add_rotor_drag(y, force);
               const Vec4& w = *wrench[stage];
               packed_rate(rate_, y, w[0], w.tail<3>(), force, k);
             });
  } else if (disturbances_.payload_count() == 0 && !disturbances_.any_hold_active()) {
    // Winds alone: their drag is push - c v with push and c fixed over the step.
    Vec3 push;
    double wind_drag;
    disturbances_.wind_force_terms(push, wind_drag);
    rk4_step(x, rk_half_, rk_full_, rk_sixth_,
             [&](const Packed& y, int stage, Packed& k) MANREG_LAMBDA_INLINE {
               Vec3 force = push - wind_drag * y.segment<3>(pk::v);
               if (drag) add_rotor_drag(y, force);
               const Vec4& w = *wrench[stage];
               packed_rate(rate_, y, w[0], w.tail<3>(), force, k);
             });
  } else {
    // The boxes ride along: stage point boxes_ + c k_{stage-1}, rates into box_stages_[stage].
    const int boxes = disturbances_.payload_count();
    DisturbanceSet::Boxes& point = box_stages_[4];
    rk4_step(x, rk_half_, rk_full_, rk_sixth_, [&](const Packed& y, int stage, Packed& k) {
      const DisturbanceSet::Boxes* at = &boxes_;
      if (stage > 0) {
        const double c = stage == 3 ? h : 0.5 * h;
        const DisturbanceSet::Boxes& prev = box_stages_[stage - 1];
        for (int i = 0; i < boxes; ++i) {
          point[i].p = boxes_[i].p + c * prev[i].p;
          point[i].v = boxes_[i].v + c * prev[i].v;
        }
        at = &point;
      }
      const Vec3 p = y.segment<3>(pk::p), v = y.segment<3>(pk::v), omega = y.segment<3>(pk::w);
      DisturbanceWrench d;
      disturbances_.evaluate(p, v, omega, *at, d, box_stages_[stage]);
      if (drag) add_rotor_drag(y, d.force);
      const Vec4& w = *wrench[stage];
      packed_rate(rate_, y, w[0], w.tail<3>() + d.torque, d.force, k);
    });
    const double s = h / 6.0;
    const auto& k1 = box_stages_[0];
    const auto& k2 = box_stages_[1];
    const auto& k3 = box_stages_[2];
    const auto& k4 = box_stages_[3];
    for (int i = 0; i < boxes; ++i) {
      boxes_[i].p += s * (k1[i].p + 2.0 * k2[i].p + 2.0 * k3[i].p + k4[i].p);
      boxes_[i].v += s * (k1[i].v + 2.0 * k2[i].v + 2.0 * k3[i].v + k4[i].v);
    }
  }
  unpack(x, body_);
}

void Simulator::write_sample(SimLog& log, const Vec3& rpy) noexcept {
  const std::size_t k = log_cursor_;
  if (k >= log.t.size()) return;
  ++log_cursor_;
  Vec3 disturbance_force = Vec3::Zero();
  if (disturbed()) {
    DisturbanceWrench d;
    DisturbanceSet::Boxes unused;
    disturbances_.evaluate(body_.p, body_.v, body_.omega, boxes_, d, unused);
    disturbance_force = d.force;
  }
  auto put3 = [k](std::vector<double>& c, const Vec3& x) {
    for (int i = 0; i < 3; ++i) c[3 * k + i] = x[i];
  };
  log.t[k] = time();
  put3(log.p, body_.p);
  put3(log.v, body_.v);
  put3(log.rpy, rpy);
  put3(log.omega, body_.omega);
  log.tau[k] = control_.tau;
  put3(log.p_ref, control_.z_ref.segment<3>(zi::p));
  put3(log.v_ref, control_.z_ref.segment<3>(zi::v));
  log.yaw_ref[k] = control_.z_ref[zi::psi];
  log.thrust_cmd[k] = control_.command.thrust;
  log.roll_cmd[k] = control_.command.roll;
  log.pitch_cmd[k] = control_.command.pitch;
  log.yaw_rate_cmd[k] = control_.command.yaw_rate;
  log.thrust[k] = motor_force_.sum();
  for (int i = 0; i < 4; ++i) log.motor_forces[4 * k + i] = motor_force_[i];
  log.motor_saturated[k] = motor_saturated_ ? 1 : 0;
  log.status[k] = static_cast<std::uint32_t>(
      attitude_out_.command_fault ? control_.status | Status::non_finite_output : control_.status);
  log.projection_status[k] = static_cast<std::uint8_t>(control_.projection.status);
  log.lyapunov[k] = control_.lyapunov;
  put3(log.disturbance_force, disturbance_force);
  if (disturbances_.payload_count() > 0) {
    put3(log.payload_position, boxes_[0].p);
    log.thread_tension[k] = disturbances_.thread_tension(0, body_.p, body_.v, boxes_);
  } else {
    put3(log.payload_position, Vec3::Constant(std::numeric_limits<double>::quiet_NaN()));
    log.thread_tension[k] = 0.0;
  }
}

MANREG_AVX_CLONES bool Simulator::advance(SimLog* log) noexcept {
  if (stopped_) return false;
  const bool log_now = log && log_phase_ == 0;
  // Between the loops' updates (every other step at the default rates) nothing is measured.
  if (attitude_phase_ == 0 || controller_phase_ == 0 || log_now || delay_line_.size() > 1)
    measure_and_control(log_now);
  motor_force_ = disturbances_.thrust_scale() * motor_state_;
  // begin_step updates holds and payloads alone: winds alone need no call.
  if (has_step_state_) disturbances_.begin_step(time(), body_.p, body_.v, boxes_);
  if (log_now) write_sample(*log, rpy_);

  integrate(has_disturbance_state_ && disturbed());
  if (has_disturbance_state_) disturbances_.end_step(boxes_);
  ++step_count_;
  if (++attitude_phase_ == attitude_every_) attitude_phase_ = 0;
  if (++controller_phase_ == controller_every_) controller_phase_ = 0;
  if (++log_phase_ == log_every_) log_phase_ = 0;
  if (++delay_slot_ == delay_line_.size()) delay_slot_ = 0;

  if (crash_reason_ == CrashReason::none) {
    const double tilt_cos = 1.0 - 2.0 * (body_.q[1] * body_.q[1] + body_.q[2] * body_.q[2]);  // R33
    // A sum of finite numbers is finite unless it overflows: then the full check decides.
    const double sum = body_.p.sum() + body_.v.sum() + body_.q.sum() + body_.omega.sum();
    const bool finite = std::isfinite(sum) || (body_.p.allFinite() && body_.v.allFinite() &&
                                               body_.q.allFinite() && body_.omega.allFinite());
    if (!finite) {
      crash_reason_ = CrashReason::non_finite;
    } else if ((!(body_.p.squaredNorm() <= max_distance2_) &&
                !(body_.p.norm() <= config_.max_distance)) ||
               (!(body_.v.squaredNorm() <= max_speed2_) &&
                !(body_.v.norm() <= config_.max_speed))) {
      crash_reason_ = CrashReason::out_of_bounds;
    } else if (-body_.p.z() < config_.floor_altitude) {
      crash_reason_ = CrashReason::floor;
    } else if (tilt_cos < cos_max_tilt_) {
      crash_reason_ = CrashReason::tilt;
    }
    if (crash_reason_ != CrashReason::none) {
      crash_time_ = time();
      motor_force_ = disturbances_.thrust_scale() * motor_state_;
      if (log) write_sample(*log, rpy_from_rotation(rotation_of(body_.q)));
      if (config_.stop_on_crash) stopped_ = true;
    }
  }
  return true;
}

bool Simulator::step() noexcept { return advance(nullptr); }

int Simulator::log_capacity(double duration) const {
  require(std::isfinite(duration) && duration >= 0.0 && duration * config_.physics_rate < 2e9,
          "duration", duration, "must be finite, >= 0 and below 2e9 physics steps");
  const long steps = std::lround(duration * config_.physics_rate);
  return static_cast<int>(steps / log_every_ + 2);
}

void Simulator::run(double duration, SimLog& log) {
  const int capacity = log_capacity(duration);
  const long steps = std::lround(duration * config_.physics_rate);
  log.resize(capacity);
  log_cursor_ = 0;
  for (long i = 0; i < steps; ++i) {
    if (!advance(&log)) break;
  }
  log.resize(static_cast<int>(log_cursor_));
  log.crashed = crashed();
  log.crash_time = crash_time_;
  log.crash_reason = crash_reason_;
}

SimLog Simulator::run(double duration) {
  SimLog log;
  run(duration, log);
  return log;
}

}  // namespace manreg
