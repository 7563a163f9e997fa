// Configuration checks shared by the constructors (never on the real-time path): they throw
// std::invalid_argument "<field> = <value>: <what>", naming the offending value.
#pragma once

#include <sstream>
#include <stdexcept>
#include <string>

namespace manreg::detail {

[[noreturn]] inline void reject(const std::string& field, double value, const char* what) {
  std::ostringstream msg;
  msg << field << " = " << value << ": " << what;
  throw std::invalid_argument(msg.str());
}

inline void require(bool ok, const std::string& field, double value, const char* what) {
  if (!ok) reject(field, value, what);
}

}  // namespace manreg::detail
