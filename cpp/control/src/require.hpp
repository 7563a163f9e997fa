// The one error-check idiom of the construction-time checks (never on the real-time path):
// a std::invalid_argument whose message names the offending value.
//   require(ok, field, value, what)  throws "<field> = <value>: <what>" unless ok
//   reject(field, value, what)       the same, unconditionally
//   fail(parts...)                   the parts streamed into one message, for the checks
//                                    whose message is not "<field> = <value>: <what>"
//   shortest(x)                      the shortest text that reads back as x (1e+200)
#pragma once

#include <charconv>
#include <sstream>
#include <stdexcept>
#include <string>

namespace manreg::detail {

template <class... Parts>
[[noreturn]] void fail(const Parts&... parts) {
  std::ostringstream msg;
  (msg << ... << parts);
  throw std::invalid_argument(msg.str());
}

[[noreturn]] inline void reject(const std::string& field, double value, const char* what) {
  fail(field, " = ", value, ": ", what);
}

inline void require(bool ok, const std::string& field, double value, const char* what) {
  if (!ok) reject(field, value, what);
}

inline std::string shortest(double x) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, x);
  return std::string(buf, r.ptr);
}

}  // namespace manreg::detail
