// Array arguments take real numbers only. pybind11's Eigen and forcecast array casters hand
// anything to numpy to convert: an array of strings ('1.5'), bools, datetimes or complex
// numbers (the imaginary part dropped) would become doubles without a word. These casters
// raise TypeError for them first, then convert as before.
//
// Include this header before any other use of the types below in every binding source that
// converts them (explicit specializations must be seen by every translation unit that uses
// the caster).
#pragma once

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <string>

#include "manreg/types.hpp"

namespace manreg_bind {

using DoubleArray =
    pybind11::array_t<double, pybind11::array::c_style | pybind11::array::forcecast>;

// Raises TypeError when `src` is a numpy array, or a list or tuple numpy makes one of, whose
// dtype is not a real number (kinds f, i, u). Anything else is left to the caster.
inline void require_real_array(pybind11::handle src) {
  namespace py = pybind11;
  if (!src) return;
  py::object array;
  if (py::isinstance<py::array>(src)) {
    array = py::reinterpret_borrow<py::object>(src);
  } else if (PyList_Check(src.ptr()) || PyTuple_Check(src.ptr())) {
    array = py::reinterpret_steal<py::object>(
        py::detail::npy_api::get().PyArray_FromAny_(src.ptr(), nullptr, 0, 0, 0, nullptr));
    if (!array) {
      PyErr_Clear();
      return;
    }
  } else {
    return;
  }
  const py::dtype dtype = py::reinterpret_borrow<py::array>(array).dtype();
  const char kind = dtype.kind();
  if (kind == 'f' || kind == 'i' || kind == 'u') return;
  const char* what = kind == 'b'                  ? "bools"
                     : kind == 'c'                ? "complex numbers"
                     : kind == 'U' || kind == 'S' ? "strings"
                     : kind == 'M' || kind == 'm' ? "datetimes"
                                                  : "non-numbers";
  throw py::type_error(std::string("expected real numbers, got an array of ") + what + " (dtype " +
                       std::string(py::str(dtype)) + "); convert it explicitly");
}

}  // namespace manreg_bind

namespace pybind11::detail {

// A fixed-size Eigen matrix: the dtype check, then pybind11's own conversion (through the
// same matrix without alignment, which has the stock caster); returned as pybind11 would.
template <typename Type>
struct strict_eigen_caster {
  using Props = EigenProps<Type>;
  using Unaligned = Eigen::Matrix<typename Type::Scalar, Type::RowsAtCompileTime,
                                  Type::ColsAtCompileTime, (Type::Options | Eigen::DontAlign),
                                  Type::MaxRowsAtCompileTime, Type::MaxColsAtCompileTime>;
  PYBIND11_TYPE_CASTER(Type, type_caster<Unaligned>::name);

  bool load(handle src, bool convert) {
    manreg_bind::require_real_array(src);
    type_caster<Unaligned> inner;
    if (!inner.load(src, convert)) return false;
    value = static_cast<Unaligned&>(inner);
    return true;
  }

  static handle cast(const Type& src, return_value_policy policy, handle parent) {
    // As pybind11's own caster for an lvalue: a view only when asked for one (a member with
    // reference_internal); automatic and automatic_reference copy (a local would dangle).
    switch (policy) {
      case return_value_policy::reference:
        return eigen_ref_array<Props>(src);
      case return_value_policy::reference_internal:
        return eigen_ref_array<Props>(src, parent);
      default:
        return eigen_array_cast<Props>(src);
    }
  }
};

template <>
struct type_caster<manreg::Vec2> : strict_eigen_caster<manreg::Vec2> {};
template <>
struct type_caster<manreg::Vec3> : strict_eigen_caster<manreg::Vec3> {};
template <>
struct type_caster<manreg::Vec4> : strict_eigen_caster<manreg::Vec4> {};
template <>
struct type_caster<manreg::Vec7> : strict_eigen_caster<manreg::Vec7> {};
template <>
struct type_caster<manreg::Mat3> : strict_eigen_caster<manreg::Mat3> {};
template <>
struct type_caster<manreg::Mat7> : strict_eigen_caster<manreg::Mat7> {};

template <>
struct type_caster<manreg_bind::DoubleArray> : pyobject_caster<manreg_bind::DoubleArray> {
  bool load(handle src, bool convert) {
    manreg_bind::require_real_array(src);
    return pyobject_caster<manreg_bind::DoubleArray>::load(src, convert);
  }
};

}  // namespace pybind11::detail
