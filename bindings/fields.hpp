// A configuration struct binds from one table of its fields (name, member, doc):
//   bind_fields(cls, std::make_tuple(field("mass", &VehicleParams::mass, "kg"), ...));
// gives the keyword-only constructor (defaults from T{}, then T::validate(), whose
// std::invalid_argument names the offending value and reaches Python as ValueError),
// a read-write property per field, __repr__ naming every field, and the static fields(), the
// names in table order (what the command line reads instead of listing them).
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <deque>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

namespace manreg_bind {

template <typename T, typename M>
struct Field {
  const char* name;
  M T::*member;
  const char* doc;
};

template <typename T, typename M>
Field<T, M> field(const char* name, M T::*member, const char* doc = "") {
  return {name, member, doc};
}

namespace fields_detail {

namespace py = pybind11;

inline bool is_enum(const py::handle& value) {
  return py::isinstance(value, py::module_::import("enum").attr("Enum"));
}

inline bool is_bound_class(const py::handle& value) {
  return py::detail::get_type_info(reinterpret_cast<PyTypeObject*>(py::type::of(value).ptr())) !=
         nullptr;
}

// A default as the signature shows it (a Python expression): TimeSource.projection,
// VehicleParams() for a nested struct (always its own defaults here), else pybind11's repr.
inline const char* default_text(const py::object& value) {
  static std::deque<std::string> texts;  // arg_v keeps the pointer: stable storage
  if (is_enum(value)) {
    texts.push_back(py::str(value).cast<std::string>());
  } else if (is_bound_class(value)) {
    texts.push_back(py::type::of(value).attr("__name__").cast<std::string>() + "()");
  } else {
    return nullptr;
  }
  return texts.back().c_str();
}

// A field's value in a repr: arrays as lists, enums as Name.member, the rest by repr().
inline std::string value_text(const py::object& value) {
  if (py::isinstance<py::array>(value)) return py::repr(value.attr("tolist")()).cast<std::string>();
  if (is_enum(value)) return py::str(value).cast<std::string>();
  return py::repr(value).cast<std::string>();
}

template <typename T, typename... M, typename... Options, std::size_t... I>
void bind(py::class_<T, Options...>& cls, const std::tuple<Field<T, M>...>& fields,
          std::index_sequence<I...>) {
  const T defaults{};
  const auto keyword = [&defaults](const auto& f) {
    py::object value = py::cast(defaults.*(f.member));
    const char* text = default_text(value);
    return py::arg_v(f.name, std::move(value), text);
  };
  cls.def(py::init([fields](const M&... values) {
            T out;
            ((out.*(std::get<I>(fields).member) = values), ...);
            out.validate();
            return out;
          }),
          py::kw_only(), keyword(std::get<I>(fields))...,
          "Every field by keyword (the defaults as shown); ValueError names a bad value.");
  (cls.def_readwrite(std::get<I>(fields).name, std::get<I>(fields).member, std::get<I>(fields).doc),
   ...);
  const std::string name = cls.attr("__name__").template cast<std::string>();
  cls.def("__repr__", [fields, name](const T& self) {
    std::string out = name + "(";
    bool first = true;
    const auto add = [&](const char* key, const py::object& value) {
      out += (first ? "" : ", ") + std::string(key) + "=" + value_text(value);
      first = false;
    };
    (add(std::get<I>(fields).name, py::cast(self.*(std::get<I>(fields).member))), ...);
    return out + ")";
  });
  const std::vector<std::string> names{std::get<I>(fields).name...};
  cls.def_static(
      "fields", [names]() { return names; },
      "The field names in order: each a keyword of the constructor and a read-write property.");
}

}  // namespace fields_detail

// The constructor, properties, __repr__ and fields() of T from its table (see the top).
template <typename T, typename... M, typename... Options>
void bind_fields(pybind11::class_<T, Options...>& cls, const std::tuple<Field<T, M>...>& fields) {
  fields_detail::bind(cls, fields, std::index_sequence_for<M...>{});
}

}  // namespace manreg_bind
