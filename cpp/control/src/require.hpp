// The one error-check idiom of the construction-time checks (never on the real-time path).
// A check is written once, as a noexcept function returning a ConfigError (ok() when the value
// is good); the throwing validate() / constructors raise it as std::invalid_argument with the
// same message. No streams and no heap: the messages are formatted into ConfigError's buffer.
//   error(field, value, what)        the ConfigError "<field> = <value>: <what>"
//   error_text(field, value, parts)  one whose message is a sentence (Message) naming it
//   Checker                          the checks of one configuration, first failure kept
//   raise(e) / raise_if(e)           throws std::invalid_argument(e.message); built without
//                                    exceptions, prints nothing and calls std::abort (the
//                                    non-throwing factories check first, so never reach it)
//   require / reject / fail          the throwing forms, for code that has no error value
//   shortest(x)                      the shortest text that reads back as x (1e+200)
// Numbers given as plain doubles print as an ostream would (6 significant digits: %g);
// Shortest{x} prints the shortest round-trip form, Digits{x, n} as %.<n>g.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <string>
#include <string_view>
#include <type_traits>

#include "manreg/config_error.hpp"
#include "manreg/real.hpp"

// A check's failure path: out of line and cold (optimised for size, off the hot text).
#if defined(__GNUC__)
#define MANREG_CHECK_COLD __attribute__((noinline, cold))
#else
#define MANREG_CHECK_COLD
#endif

namespace manreg {
inline namespace MANREG_ABI {
namespace detail {

struct Shortest {
  double x;
};
struct Digits {  // printf's %.<n>g
  double x;
  int n;
};
struct Fixed {  // printf's %.<n>f (std::to_string's %f: n = 6)
  double x;
  int n;
};

// x as printf's %.<digits>g (digits 0: the shortest text that reads back as x), into b
// (at least 32 bytes); returns the length. Exact through std::to_chars; built with
// MANREG_COMPACT_NUMBERS (the embedded image: libstdc++'s floating to_chars is 130 KB of
// flash) a few lines of arithmetic, right to about 15 digits.
std::size_t format_number(char* b, double x, int digits) noexcept;
// The compact one (compiled everywhere, so that the host tests it): %.<p>g by scaling into
// [1, 10), each step of 10 rounding, so beyond ~15 digits the last ones may differ from
// printf's; "shortest" (p 0) is 15 digits.
std::size_t compact_number(char* b, double x, int p) noexcept;

// Text in a fixed buffer, truncated when longer (always NUL-terminated). Out of line
// (config_error.cpp): each check's call site stays a call.
class Message {
 public:
  Message() noexcept { buf_[0] = '\0'; }
  Message& operator<<(std::string_view s) noexcept;
  Message& operator<<(const char* s) noexcept { return *this << std::string_view(s ? s : ""); }
  Message& operator<<(const std::string& s) noexcept { return *this << std::string_view(s); }
  Message& operator<<(char c) noexcept { return *this << std::string_view(&c, 1); }
  Message& operator<<(double x) noexcept { return *this << Digits{x, 6}; }
  Message& operator<<(float x) noexcept { return *this << Digits{x, 6}; }
  Message& operator<<(Shortest s) noexcept { return *this << Digits{s.x, 0}; }
  Message& operator<<(Digits d) noexcept;
  Message& operator<<(Fixed f) noexcept;
  template <class Int, std::enable_if_t<std::is_integral_v<Int> && !std::is_same_v<Int, bool> &&
                                            !std::is_same_v<Int, char>,
                                        int> = 0>
  Message& operator<<(Int x) noexcept {
    if constexpr (std::is_signed_v<Int>)
      return append_signed(static_cast<long long>(x));
    else
      return append_unsigned(static_cast<unsigned long long>(x));
  }
  // A matrix as Eigen's default operator<< prints it: 6 digits, columns right-aligned to the
  // widest coefficient, " " between columns, "\n" between rows.
  template <class Derived>
  Message& operator<<(const Eigen::DenseBase<Derived>& x) noexcept {
    char b[32];
    std::size_t width = 0;
    for (Eigen::Index i = 0; i < x.rows(); ++i)
      for (Eigen::Index j = 0; j < x.cols(); ++j)
        width = std::max(width, format_number(b, x(i, j), 6));
    for (Eigen::Index i = 0; i < x.rows(); ++i) {
      if (i > 0) *this << '\n';
      for (Eigen::Index j = 0; j < x.cols(); ++j) {
        if (j > 0) *this << ' ';
        const std::size_t n = format_number(b, x(i, j), 6);
        for (std::size_t k = n; k < width; ++k) *this << ' ';
        *this << std::string_view(b, n);
      }
    }
    return *this;
  }
  const char* c_str() const noexcept { return buf_; }
  std::string_view view() const noexcept { return std::string_view(buf_, n_); }

 private:
  Message& append_signed(long long x) noexcept;
  Message& append_unsigned(unsigned long long x) noexcept;

  static constexpr std::size_t kSize = ConfigError::kMessageSize;
  char buf_[kSize];
  std::size_t n_ = 0;
};

void copy_text(char* dst, std::size_t size, std::string_view s) noexcept;

// A ConfigError naming `field` (and its value) with the message `text`.
ConfigError error_text(std::string_view field, double value, const Message& text,
                       ErrorCode code = ErrorCode::invalid_argument) noexcept;

// "<field> = <value>: <what>"
ConfigError error(std::string_view field, double value, const char* what) noexcept;

// Runs the checks of one configuration and keeps the first failure (the later checks still
// run, on possibly bad values, but are not reported). Fields are named prefix + field [+ [i]].
// A check's call site is its condition and one call on failure (out of line, cold): a float
// value is widened to double in there, not at each site.
class Checker {
 public:
  explicit Checker(std::string_view prefix = {}) noexcept : prefix_(prefix) {}
  bool failed() const noexcept { return !error_.ok(); }
  const ConfigError& result() const noexcept { return error_; }

  template <class T>
  void require(bool ok, const char* field, T value, const char* what) noexcept {
    if (!ok) fail(field, -1, wide(value), what);
  }
  template <class T>
  void require(bool ok, const char* field, int index, T value, const char* what) noexcept {
    if (!ok) fail(field, index, wide(value), what);
  }
  // A failure whose message is a sentence (not "<field> = <value>: <what>").
  void require_text(bool ok, std::string_view field, double value, const Message& text) noexcept;
  // A nested configuration's check.
  void add(const ConfigError& e) noexcept {
    if (!failed() && !e.ok()) error_ = e;
  }

 private:
  // Real stays Real up to the call (widened inside); integers and double become double.
  template <class T>
  static auto wide(T x) noexcept {
    if constexpr (std::is_same_v<T, Real>)
      return x;
    else
      return static_cast<double>(x);
  }
  // When nothing has failed yet: prefix + field (+ "[index]" when index >= 0) = value: what
  MANREG_CHECK_COLD void fail(const char* field, int index, double value,
                              const char* what) noexcept;
#if defined(MANREG_CONTROL_FLOAT)
  MANREG_CHECK_COLD void fail(const char* field, int index, float value, const char* what) noexcept;
#endif

  std::string_view prefix_;
  ConfigError error_;
};

[[noreturn]] void raise(const ConfigError& e);

inline void raise_if(const ConfigError& e) {
  if (!e.ok()) raise(e);
}

// The throwing forms. fail: the parts (text, numbers) in one message.
template <class... Parts>
[[noreturn]] void fail(const Parts&... parts) {
  Message m;
  (m << ... << parts);
  raise(error_text("", std::nan(""), m));
}

[[noreturn]] inline void reject(std::string_view field, double value, const char* what) {
  raise(error(field, value, what));
}

inline void require(bool ok, std::string_view field, double value, const char* what) {
  if (!ok) reject(field, value, what);
}

inline std::string shortest(double x) {
  char buf[32];
  return std::string(buf, format_number(buf, x, 0));
}

}  // namespace detail
}  // namespace MANREG_ABI
}  // namespace manreg
