// The projection operator pi(z) = argmin_tau ||z - z_d(tau)||_P^2.
#include <pybind11/eigen.h>
#include <pybind11/native_enum.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <algorithm>

#include "strict_arrays.hpp"  // before any use of the Eigen casters

#include "fields.hpp"

#include <cmath>
#include <limits>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "manreg/projection.hpp"

namespace py = pybind11;
using namespace manreg;
using manreg_bind::bind_fields;
using manreg_bind::field;

namespace {

using DoubleArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

std::string shape_of(const py::array& a) {
  std::ostringstream s;
  s << "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) s << (i ? ", " : "") << a.shape(i);
  s << (a.ndim() == 1 ? ",)" : ")");
  return s.str();
}

DoubleArray as_doubles(const py::handle& obj, const char* name) {
  DoubleArray a = DoubleArray::ensure(obj);
  if (!a) {
    PyErr_Clear();
    throw py::type_error(std::string(name) + " must be an array of numbers, got " +
                         std::string(py::str(py::type::of(obj).attr("__name__"))));
  }
  return a;
}

Vec7 as_state(const py::handle& obj, const char* name) {
  const DoubleArray a = as_doubles(obj, name);
  if (a.ndim() != 1 || a.shape(0) != 7)
    throw py::value_error(std::string(name) + " must have shape (7,) [p (3), v (3), psi], got " +
                          shape_of(a));
  return Eigen::Map<const Vec7>(a.data());
}

Mat7 as_metric(const py::handle& obj) {
  const DoubleArray a = as_doubles(obj, "P");
  if (a.ndim() != 2 || a.shape(0) != 7 || a.shape(1) != 7)
    throw py::value_error("P must have shape (7, 7), got " + shape_of(a));
  return Eigen::Map<const Eigen::Matrix<double, 7, 7, Eigen::RowMajor>>(a.data());
}

double as_time(const std::optional<double>& t) {
  return t ? *t : std::numeric_limits<double>::quiet_NaN();
}

std::string repr(const ProjectionResult& r) {
  std::ostringstream s;
  s.precision(12);
  s << "ProjectionResult(tau=" << r.tau << ", cost=" << r.cost << ", gradient=" << r.gradient
    << ", iterations=" << r.iterations << ", evaluations=" << r.evaluations
    << ", status=" << to_string(r.status) << ")";
  return s.str();
}

}  // namespace

void bind_projection(py::module_& m) {
  py::native_enum<ProjectionStatus>(m, "ProjectionStatus", "enum.Enum", "How a projection ended.")
      .value("converged", ProjectionStatus::converged, "interior minimum, |g| and |dtau| small")
      .value("clamped_start", ProjectionStatus::clamped_start,
             "finite maneuver, KKT point at tau = 0")
      .value("clamped_end", ProjectionStatus::clamped_end, "finite maneuver, KKT point at tau = T")
      .value("degenerate", ProjectionStatus::degenerate,
             "z_d' = 0 there, or several tau equally close: tau valid, not unique")
      .value("fell_back_to_global", ProjectionStatus::fell_back_to_global,
             "warm Newton failed or left the local tube; the global result is returned")
      .value("not_converged", ProjectionStatus::not_converged,
             "iteration cap hit; the best tau found is returned")
      .value("invalid_input", ProjectionStatus::invalid_input,
             "non-finite z or tau_prev; tau is the previous one (or 0)")
      .finalize();

  py::class_<ProjectionResult>(m, "ProjectionResult", "The answer of one projection.")
      .def(py::init<>())
      .def_readonly("tau", &ProjectionResult::tau,
                    "s; unwrapped for periodic maneuvers (near the hint or tau_prev)")
      .def_readonly("cost", &ProjectionResult::cost, "||z - z_d(tau)||_P^2, yaw wrapped")
      .def_readonly("gradient", &ProjectionResult::gradient,
                    "d cost / d tau / 2 = -(z - z_d)^T P z_d'")
      .def_readonly("iterations", &ProjectionResult::iterations, "Newton iterations")
      .def_readonly("evaluations", &ProjectionResult::evaluations, "trajectory evaluations")
      .def_readonly("status", &ProjectionResult::status)
      .def("__repr__", [](const ProjectionResult& r) { return repr(r); });

  using O = ProjectorOptions;
  py::class_<O> options(m, "ProjectorOptions",
                        "Settings of a Projector, checked when it is built.");
  bind_fields(
      options,
      std::make_tuple(
          field("table_size", &O::table_size, "samples over one duration; 0 = auto (2000)"),
          field("max_iterations", &O::max_iterations, "warm Newton cap"),
          field("tau_tolerance", &O::tau_tolerance, "s, stop when the Newton step is below"),
          field("gradient_tolerance", &O::gradient_tolerance,
                "where the cost is flat in tau, stop when |g| <= tol (1 + ||z_d'||_P^2)"),
          field("warm_window", &O::warm_window,
                "s, half-width of the warm bracket; 0 = max(4 table spacings, 0.05 s)"),
          field("hysteresis", &O::hysteresis,
                "relative cost; ties within it go to the candidate nearest the hint"),
          field("hysteresis_cost", &O::hysteresis_cost,
                "absolute cost; with a hint, a minimum within it of the best is kept when it lies "
                "nearer the hint (branch hysteresis)"),
          field("degenerate_speed", &O::degenerate_speed, "||z_d'||_P below this is degenerate")));
  options.def("validate", &O::validate, "Raise ValueError naming a bad field.");

  py::class_<UniquenessTube>(m, "UniquenessTube",
                             "Where pi is unique: ||z - z_d||_P^2 < c_star (inf: everywhere).")
      .def_readonly("c_star", &UniquenessTube::c_star, "min(rho_local, bottleneck / 2)^2")
      .def_readonly("rho_local", &UniquenessTube::rho_local,
                    "smallest radius of curvature of the whitened curve W z_d")
      .def_readonly("bottleneck", &UniquenessTube::bottleneck,
                    "smallest P-distance between parts of the curve far apart along it")
      .def("__repr__", [](const UniquenessTube& t) {
        std::ostringstream s;
        s << "UniquenessTube(c_star=" << t.c_star << ", rho_local=" << t.rho_local
          << ", bottleneck=" << t.bottleneck << ")";
        return s.str();
      });

  py::class_<Projector>(m, "Projector",
                        "pi(z) = argmin_tau ||z - z_d(tau)||_P^2 over a trajectory: a table "
                        "scan for the global answer, safeguarded Newton for the warm one.")
      .def(py::init([](const Trajectory& trajectory, const py::handle& P,
                       const ProjectorOptions& options) {
             return Projector(trajectory, as_metric(P), options);
           }),
           py::arg("trajectory"), py::arg("P"), py::arg("options") = ProjectorOptions{},
           "P: (7, 7) symmetric positive definite metric on z = [p; v; psi].")
      .def(
          "project_global",
          [](const Projector& p, const py::handle& z, std::optional<double> tau_hint) {
            return p.project_global(as_state(z, "z"), as_time(tau_hint));
          },
          py::arg("z"), py::arg("tau_hint") = py::none(),
          "Global search over the whole table, then Newton polish. Ties go to tau_hint; "
          "periodic answers are unwrapped near it.")
      .def(
          "project_after",
          [](const Projector& p, const py::handle& z, double tau_min) {
            return p.project_after(as_state(z, "z"), tau_min);
          },
          py::arg("z"), py::arg("tau_min"),
          "The global search restricted to tau >= tau_min on a finite maneuver (the plain "
          "global search on a periodic one, or when tau_min <= 0).")
      .def(
          "project_warm",
          [](const Projector& p, const py::handle& z, double tau_prev) {
            return p.project_warm(as_state(z, "z"), tau_prev);
          },
          py::arg("z"), py::arg("tau_prev"),
          "Newton from tau_prev (the control-loop mode); global when that fails.")
      .def(
          "cost",
          [](const Projector& p, const py::handle& z, double tau) {
            return p.cost(as_state(z, "z"), tau);
          },
          py::arg("z"), py::arg("tau"), "||z - z_d(tau)||_P^2 with the yaw error wrapped.")
      .def(
          "project_batch",
          [](const Projector& p, const py::handle& Z, bool warm, std::optional<double> tau0) {
            const DoubleArray a = as_doubles(Z, "Z");
            if (a.ndim() != 2 || a.shape(1) != 7)
              throw py::value_error("Z must have shape (N, 7), got " + shape_of(a));
            if (a.shape(0) > std::numeric_limits<int>::max())
              throw py::value_error("Z has too many rows");
            const int n = static_cast<int>(a.shape(0));
            py::array_t<double> tau(n), cost(n), gradient(n);
            py::array_t<std::uint8_t> status(n);
            py::array_t<std::int32_t> iterations(n), evaluations(n);
            auto t = tau.mutable_unchecked<1>();
            auto c = cost.mutable_unchecked<1>();
            auto g = gradient.mutable_unchecked<1>();
            auto s = status.mutable_unchecked<1>();
            auto it = iterations.mutable_unchecked<1>();
            auto ev = evaluations.mutable_unchecked<1>();
            {
              // In chunks through a stack buffer, the warm chain carried across them: no
              // N-sized temporary (for large N a fresh mapping, page faults on every call).
              py::gil_scoped_release release;
              constexpr int kChunk = 256;
              ProjectionResult out[kChunk];
              double chain = as_time(tau0);
              bool chained = false;
              for (int begin = 0; begin < n; begin += kChunk) {
                const int m = std::min(kChunk, n - begin);
                p.project_sequence(a.data() + static_cast<std::size_t>(begin) * 7, m, warm,
                                   chained ? chain : as_time(tau0), out, chained);
                for (int k = 0; k < m; ++k) {
                  const ProjectionResult& r = out[k];
                  const int i = begin + k;
                  t(i) = r.tau;
                  c(i) = r.cost;
                  g(i) = r.gradient;
                  s(i) = static_cast<std::uint8_t>(r.status);
                  it(i) = r.iterations;
                  ev(i) = r.evaluations;
                  if (warm && r.status != ProjectionStatus::invalid_input) {
                    chain = r.tau;
                    chained = true;
                  }
                }
              }
            }
            py::dict result;
            result["tau"] = tau;
            result["cost"] = cost;
            result["gradient"] = gradient;
            result["status"] = status;
            result["iterations"] = iterations;
            result["evaluations"] = evaluations;
            return result;
          },
          py::arg("Z"), py::arg("warm") = true, py::arg("tau0") = py::none(),
          "Project the rows of Z (N, 7). warm: each from the previous answer, the first "
          "globally near tau0; otherwise every row globally with hint tau0. Returns a dict of "
          "arrays: tau, cost, gradient (float64), status (uint8, ProjectionStatus values), "
          "iterations, evaluations (int32). Runs without the GIL.")
      .def("uniqueness_tube", &Projector::uniqueness_tube,
           "The tube ||z - z_d||_P^2 < c_star where pi is unique.")
      .def_property_readonly("trajectory", &Projector::trajectory,
                             py::return_value_policy::reference_internal)
      .def_property_readonly("metric", &Projector::metric, py::return_value_policy::copy,
                             "P (7, 7), symmetrized")
      .def_property_readonly("options", &Projector::options, py::return_value_policy::copy)
      .def_property_readonly("table_size", &Projector::table_size, "samples in the table")
      .def_property_readonly("table_spacing", &Projector::table_spacing, "s between samples")
      .def("__repr__", [](const Projector& p) {
        std::ostringstream s;
        s << "Projector(duration=" << p.trajectory().duration()
          << ", periodic=" << (p.trajectory().periodic() ? "True" : "False")
          << ", table_size=" << p.table_size() << ")";
        return s.str();
      });
}
