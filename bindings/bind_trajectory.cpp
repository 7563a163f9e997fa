// Trajectory: factories, flat outputs, and vectorized state / input references.
#include <pybind11/eigen.h>
#include <pybind11/native_enum.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "strict_arrays.hpp"  // before any use of the Eigen casters

#include <limits>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "manreg/trajectory.hpp"

namespace py = pybind11;
using manreg::FlatOutput;
using manreg::StateJet;
using manreg::Trajectory;
using manreg::Vec3;

namespace {

using manreg_bind::DoubleArray;  // real numbers only (strict_arrays.hpp)

// A 1-D array of taus (a scalar is refused: the vectorized calls return (N, ...) arrays).
DoubleArray as_taus(const DoubleArray& taus, const char* name) {
  if (taus.ndim() != 1)
    throw py::value_error(std::string(name) + " must be a 1-D array, got " +
                          std::to_string(taus.ndim()) + " dimensions");
  return taus;
}

py::array_t<double> matrix(py::ssize_t rows, py::ssize_t cols) {
  return py::array_t<double>({rows, cols});
}

// (N,) taus -> (N, Cols) rows, row i = row_at(tau_i) (a fixed-size Eigen vector).
template <int Cols, class RowAt>
py::array_t<double> rows_at_taus(const DoubleArray& taus_in, RowAt row_at) {
  const DoubleArray taus = as_taus(taus_in, "taus");
  const py::ssize_t n = taus.shape(0);
  py::array_t<double> out = matrix(n, Cols);
  auto o = out.mutable_unchecked<2>();
  const double* tau = taus.data();
  for (py::ssize_t i = 0; i < n; ++i) {
    const Eigen::Matrix<double, Cols, 1> row = row_at(tau[i]);
    for (int k = 0; k < Cols; ++k) o(i, k) = row(k);
  }
  return out;
}

std::string shape_str(const py::array& a) {
  std::ostringstream s;
  s << "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) s << (i ? ", " : "") << a.shape(i);
  s << (a.ndim() == 1 ? ",)" : ")");
  return s.str();
}

const char* kind_name(Trajectory::Kind k) {
  switch (k) {
    case Trajectory::Kind::circle:
      return "circle";
    case Trajectory::Kind::line:
      return "line";
    case Trajectory::Kind::lemniscate:
      return "lemniscate";
    case Trajectory::Kind::piecewise_polynomial:
      return "piecewise_polynomial";
  }
  return "?";
}

Trajectory piecewise_from_numpy(const DoubleArray& durations, const DoubleArray& coefficients,
                                bool periodic) {
  if (durations.ndim() != 1)
    throw py::value_error("durations must be a 1-D array, got shape " + shape_str(durations));
  const py::ssize_t pieces = durations.shape(0);
  std::vector<double> d(durations.data(), durations.data() + pieces);
  std::vector<double> c(
      static_cast<std::size_t>(pieces) * Trajectory::kChannels * Trajectory::kCoefficients, 0.0);
  if (coefficients.ndim() == 3) {
    // (pieces, 4, K) with K <= 10 powers: lower degrees are padded with zeros.
    const py::ssize_t K = coefficients.shape(2);
    if (coefficients.shape(0) != pieces || coefficients.shape(1) != Trajectory::kChannels ||
        K < 1 || K > Trajectory::kCoefficients)
      throw py::value_error(
          "coefficients must have shape (pieces, 4, K) with pieces = " + std::to_string(pieces) +
          " and 1 <= K <= 10, got " + shape_str(coefficients));
    auto in = coefficients.unchecked<3>();
    for (py::ssize_t i = 0; i < pieces; ++i)
      for (py::ssize_t ch = 0; ch < Trajectory::kChannels; ++ch)
        for (py::ssize_t k = 0; k < K; ++k)
          c[(i * Trajectory::kChannels + ch) * Trajectory::kCoefficients + k] = in(i, ch, k);
  } else if (coefficients.ndim() == 1) {
    c.assign(coefficients.data(), coefficients.data() + coefficients.shape(0));
  } else {
    throw py::value_error("coefficients must have shape (pieces, 4, K) or be flat, got " +
                          shape_str(coefficients));
  }
  return Trajectory::piecewise_polynomial(d, c, periodic);
}

Trajectory samples_from_numpy(const DoubleArray& times, const DoubleArray& positions,
                              const std::optional<DoubleArray>& yaw) {
  if (times.ndim() != 1)
    throw py::value_error("times must be a 1-D array, got shape " + shape_str(times));
  const py::ssize_t n = times.shape(0);
  if (positions.ndim() != 2 || positions.shape(1) != 3 || positions.shape(0) != n)
    throw py::value_error("positions must have shape (" + std::to_string(n) +
                          ", 3) to match times, got " + shape_str(positions));
  std::vector<double> t(times.data(), times.data() + n);
  std::vector<Vec3> p(static_cast<std::size_t>(n));
  auto pos = positions.unchecked<2>();
  for (py::ssize_t i = 0; i < n; ++i) p[i] = Vec3(pos(i, 0), pos(i, 1), pos(i, 2));
  std::vector<double> y;
  if (yaw) {
    if (yaw->ndim() != 1 || yaw->shape(0) != n)
      throw py::value_error("yaw must have shape (" + std::to_string(n) +
                            ",) to match times, got " + shape_str(*yaw));
    y.assign(yaw->data(), yaw->data() + n);
  }
  return Trajectory::from_samples(t, p, y);
}

}  // namespace

void bind_trajectory(py::module_& m) {
  py::native_enum<Trajectory::Kind>(m, "TrajectoryKind", "enum.Enum",
                                    "How a Trajectory is represented.")
      .value("circle", Trajectory::Kind::circle)
      .value("line", Trajectory::Kind::line)
      .value("lemniscate", Trajectory::Kind::lemniscate)
      .value("piecewise_polynomial", Trajectory::Kind::piecewise_polynomial)
      .finalize();

  py::class_<FlatOutput>(m, "FlatOutput",
                         "The flat output at one tau: position p (NED) with derivatives v, a, "
                         "j (jerk), s (snap), and yaw with its first two derivatives.")
      .def(py::init<>())
      .def_readonly("p", &FlatOutput::p, "position, NED [m]")
      .def_readonly("v", &FlatOutput::v, "velocity [m/s]")
      .def_readonly("a", &FlatOutput::a, "acceleration [m/s^2]")
      .def_readonly("j", &FlatOutput::j, "jerk [m/s^3]")
      .def_readonly("s", &FlatOutput::s, "snap [m/s^4]")
      .def_readonly("yaw", &FlatOutput::yaw, "yaw [rad]")
      .def_readonly("yaw_rate", &FlatOutput::yaw_rate, "yaw rate [rad/s]")
      .def_readonly("yaw_accel", &FlatOutput::yaw_accel, "yaw acceleration [rad/s^2]")
      .def("__repr__", [](const FlatOutput& f) {
        std::ostringstream s;
        s << "FlatOutput(p=[" << f.p.x() << ", " << f.p.y() << ", " << f.p.z() << "], v=["
          << f.v.x() << ", " << f.v.y() << ", " << f.v.z() << "], yaw=" << f.yaw << ")";
        return s.str();
      });

  py::class_<Trajectory>(m, "Trajectory",
                         "A maneuver as a flat-output curve (p(tau), yaw(tau)) with derivatives "
                         "up to snap. Build it with a static factory. Periodic curves take tau "
                         "modulo the period; finite ones hold their end points at rest outside "
                         "[0, duration].")
      .def_static("circle", &Trajectory::circle, py::arg("center"), py::arg("radius"),
                  py::arg("speed"), py::arg("yaw") = 0.0, py::arg("phase") = 0.0,
                  py::arg("direction") = 1,
                  "Horizontal circle at constant speed, periodic: p = center + radius [cos a, "
                  "sin a, 0], a = phase + direction (speed / radius) tau. direction +1 turns "
                  "from north to east (clockwise seen from above), -1 the other way.")
      .def_static("line", &Trajectory::line, py::arg("start"), py::arg("end"), py::arg("speed"),
                  py::arg("yaw") = 0.0, "Straight segment at constant speed; finite.")
      .def_static("hover", &Trajectory::hover, py::arg("point"), py::arg("yaw") = 0.0,
                  py::arg("duration") = std::numeric_limits<double>::infinity(),
                  "At rest at `point` with heading `yaw`: finite of length `duration`, or "
                  "periodic (period 1 s) when duration is inf.")
      .def_static("lemniscate", &Trajectory::lemniscate, py::arg("center"),
                  py::arg("half_length_x"), py::arg("half_width_y"), py::arg("period"),
                  py::arg("yaw") = 0.0,
                  "Lemniscate of Gerono, periodic: p = center + [ax sin(w tau), ay sin(2 w "
                  "tau) / 2, 0], w = 2 pi / period; crosses itself at the centre.")
      .def_static("turn", &Trajectory::turn, py::arg("start"), py::arg("heading"),
                  py::arg("turn_angle"), py::arg("speed"), py::arg("leg_in"), py::arg("leg_out"),
                  py::arg("corner_radius"), py::arg("ramp_time"), py::arg("yaw") = 0.0,
                  "A horizontal turn from rest to rest: ramp up along `heading` (rad from "
                  "north) to `speed` in `ramp_time`, straight, a smooth corner of about "
                  "`corner_radius` turning by `turn_angle` (positive = right seen from above), "
                  "straight, ramp down. leg_in / leg_out: start to vertex, vertex to end. "
                  "Piecewise polynomial, C^4.")
      .def_static("piecewise_polynomial", &piecewise_from_numpy, py::arg("durations"),
                  py::arg("coefficients"), py::arg("periodic") = false,
                  "Pieces of polynomials in local time. durations (P,), coefficients (P, 4, K) "
                  "with channels x, y, z, yaw and K <= 10 ascending powers (or flat, P*40). "
                  "A periodic curve must close with continuous p, v, a.")
      .def_static(
          "from_crazyswarm_csv",
          [](const py::object& path, const Vec3& offset_ned, double max_gap) {
            const std::string p = py::str(py::module_::import("os").attr("fspath")(path));
            return Trajectory::from_crazyswarm_csv(p, offset_ned, max_gap);
          },
          py::arg("path"), py::arg("offset_ned") = Vec3::Zero(), py::arg("max_gap") = 1e-3,
          "Load a Crazyswarm / Crazyswarm2 uav_trajectory CSV (z-up), converted to NED "
          "(x, -y, -z, -yaw) and shifted by offset_ned. A piece starting more than max_gap "
          "(m) from the previous one's end raises ValueError (inf: no check).")
      .def_static("from_crazyswarm_text", &Trajectory::from_crazyswarm_text, py::arg("text"),
                  py::arg("offset_ned") = Vec3::Zero(), py::arg("max_gap") = 1e-3,
                  "Like from_crazyswarm_csv, from the file's text.")
      .def_static("from_samples", &samples_from_numpy, py::arg("times"), py::arg("positions"),
                  py::arg("yaw") = py::none(),
                  "Interpolating quintic spline (C^4, not-a-knot ends) through samples: times "
                  "(N,) strictly increasing, N >= 6, positions (N, 3), yaw (N,) or None "
                  "(unwrapped before interpolation). tau = 0 is the first sample.")
      .def_property_readonly("kind", &Trajectory::kind, "The TrajectoryKind.")
      .def_property_readonly("periodic", &Trajectory::periodic, "Whether tau wraps.")
      .def_property_readonly("duration", &Trajectory::duration,
                             "The period (periodic) or the length in time (finite) [s].")
      .def_property_readonly("piece_count", &Trajectory::piece_count,
                             "Number of polynomial pieces (0 for analytic curves).")
      .def_property_readonly(
          "piece_durations",
          [](const Trajectory& t) {
            const auto& d = t.piece_durations();
            py::array_t<double> out(static_cast<py::ssize_t>(d.size()));
            std::copy(d.begin(), d.end(), out.mutable_data());
            return out;
          },
          "Durations of the pieces, (P,) [s] (a copy).")
      .def_property_readonly(
          "piece_coefficients",
          [](const Trajectory& t) {
            const auto& c = t.piece_coefficients();
            py::array_t<double> out({static_cast<py::ssize_t>(t.piece_count()),
                                     static_cast<py::ssize_t>(Trajectory::kChannels),
                                     static_cast<py::ssize_t>(Trajectory::kCoefficients)});
            std::copy(c.begin(), c.end(), out.mutable_data());
            return out;
          },
          "Coefficients (P, 4, 10): [piece][x, y, z, yaw][power], ascending, local time "
          "(a copy).")
      .def(
          "evaluate",
          [](const Trajectory& t, double tau) {
            FlatOutput f;
            t.evaluate(tau, f);
            return f;
          },
          py::arg("tau"), "The FlatOutput at tau.")
      .def("state", &Trajectory::state, py::arg("tau"), "z_d(tau) = [p; v; yaw], (7,).")
      .def(
          "states",
          [](const Trajectory& t, const DoubleArray& taus_in) {
            const DoubleArray taus = as_taus(taus_in, "taus");
            const py::ssize_t n = taus.shape(0);
            py::array_t<double> out = matrix(n, 7);
            auto o = out.mutable_unchecked<2>();
            const double* tau = taus.data();
            StateJet jet;
            for (py::ssize_t i = 0; i < n; ++i) {
              t.evaluate_state(tau[i], jet);
              for (int k = 0; k < 7; ++k) o(i, k) = jet.z(k);
            }
            return out;
          },
          py::arg("taus"), "z_d at each tau: (N,) -> (N, 7).")
      .def(
          "state_jets",
          [](const Trajectory& t, const DoubleArray& taus_in) {
            const DoubleArray taus = as_taus(taus_in, "taus");
            const py::ssize_t n = taus.shape(0);
            py::array_t<double> z = matrix(n, 7), dz = matrix(n, 7), ddz = matrix(n, 7);
            auto oz = z.mutable_unchecked<2>();
            auto odz = dz.mutable_unchecked<2>();
            auto oddz = ddz.mutable_unchecked<2>();
            const double* tau = taus.data();
            StateJet jet;
            for (py::ssize_t i = 0; i < n; ++i) {
              t.evaluate_state(tau[i], jet);
              for (int k = 0; k < 7; ++k) {
                oz(i, k) = jet.z(k);
                odz(i, k) = jet.dz(k);
                oddz(i, k) = jet.ddz(k);
              }
            }
            return py::make_tuple(z, dz, ddz);
          },
          py::arg("taus"), "(z, dz, ddz), each (N, 7): z_d and its first two tau-derivatives.")
      .def("input", &Trajectory::input, py::arg("vehicle"), py::arg("tau"),
           "u_d(tau) by differential flatness (exact, no limits), an AttitudeCommand.")
      .def(
          "inputs",
          [](const Trajectory& t, const manreg::VehicleParams& vehicle, const DoubleArray& taus) {
            return rows_at_taus<4>(taus,
                                   [&](double tau) { return t.input(vehicle, tau).as_vector(); });
          },
          py::arg("vehicle"), py::arg("taus"),
          "u_d at each tau: (N,) -> (N, 4) rows [thrust, roll, pitch, yaw_rate].")
      .def("starting_at", &Trajectory::starting_at, py::arg("tau0"),
           "The same curve started late, tau -> self(tau0 + tau): a finite maneuver keeps what "
           "is left after tau0, a periodic one starts its period there. Polynomial pieces are "
           "cut at tau0 and re-expanded; a circle shifts its phase, a line its start; a "
           "lemniscate raises ValueError.")
      .def("body_rate", &Trajectory::body_rate, py::arg("vehicle"), py::arg("tau"),
           "omega_d(tau), rad/s: the body rates of the reference attitude of input(), exact "
           "from the jerk and the yaw rate.")
      .def(
          "body_rates",
          [](const Trajectory& t, const manreg::VehicleParams& vehicle, const DoubleArray& taus) {
            return rows_at_taus<3>(taus, [&](double tau) { return t.body_rate(vehicle, tau); });
          },
          py::arg("vehicle"), py::arg("taus"), "omega_d at each tau: (N,) -> (N, 3).")
      .def("rigid_body_state", &Trajectory::rigid_body_state, py::arg("vehicle"), py::arg("tau"),
           "The RigidBodyState exactly on the reference at tau: p_d, v_d, the reference "
           "attitude R_d and its body rates omega_d.")
      .def("__repr__", [](const Trajectory& t) {
        std::ostringstream s;
        s << "Trajectory(kind=" << kind_name(t.kind())
          << ", periodic=" << (t.periodic() ? "True" : "False") << ", duration=" << t.duration();
        if (t.kind() == Trajectory::Kind::piecewise_polynomial) s << ", pieces=" << t.piece_count();
        s << ")";
        return s.str();
      });
}
