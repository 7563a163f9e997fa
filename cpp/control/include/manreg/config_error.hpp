// A construction-time error as a value: what the non-throwing factories return, and what the
// throwing validate() and constructors throw (std::invalid_argument with the same message).
// Fixed size, no heap: it can be returned on a target built without exceptions.
#pragma once

#include <cstddef>
#include <cstdint>
#include "manreg/real.hpp"

namespace manreg {
inline namespace MANREG_ABI {

enum class ErrorCode : std::uint8_t {
  ok = 0,
  invalid_argument,  // a bad value: field, value and message name it
  null_argument,     // a required pointer or object is missing
};

struct ConfigError {
  static constexpr std::size_t kFieldSize = 64;
  static constexpr std::size_t kMessageSize = 384;

  ErrorCode code = ErrorCode::ok;
  double value = 0.0;               // the offending value (NaN when there is no single one)
  char field[kFieldSize] = {};      // its name, e.g. "Gains.kp[1]" (truncated if longer)
  char message[kMessageSize] = {};  // "<field> = <value>: <what>" or a sentence naming it

  bool ok() const noexcept { return code == ErrorCode::ok; }
  const char* what() const noexcept { return message; }
};

}  // namespace MANREG_ABI
}  // namespace manreg
