// The formatting and raising of construction-time errors (require.hpp): fixed buffers, no
// streams, no heap.
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#if defined(__cpp_exceptions)
#include <stdexcept>
#endif
#if !defined(MANREG_COMPACT_NUMBERS)
#include <charconv>
#endif

#include "manreg/real.hpp"
#include "require.hpp"

namespace manreg {
inline namespace MANREG_ABI {
namespace detail {

std::size_t compact_number(char* b, double x, int p) noexcept {
  char* o = b;
  if (std::signbit(x)) *o++ = '-';
  x = std::abs(x);
  if (std::isnan(x) || std::isinf(x) || x == 0.0) {
    const char* t = std::isnan(x) ? "nan" : std::isinf(x) ? "inf" : "0";
    const std::size_t n = std::strlen(t);
    std::memcpy(o, t, n);
    return static_cast<std::size_t>(o - b) + n;
  }
  if (p <= 0) p = 15;  // "shortest"
  p = std::min(p, 17);
  int e = 0;
  double m = x;
  while (m >= 1e100) m *= 1e-100, e += 100;
  while (m < 1e-100) m *= 1e100, e -= 100;
  while (m >= 10.0) m /= 10.0, ++e;
  while (m < 1.0) m *= 10.0, --e;
  double scale = 1.0;
  for (int i = 1; i < p; ++i) scale *= 10.0;
  unsigned long long digits = static_cast<unsigned long long>(std::llround(m * scale));
  if (digits >= static_cast<unsigned long long>(scale * 10.0)) {
    digits = (digits + 5) / 10;
    ++e;
  }
  char s[20];
  for (int i = p - 1; i >= 0; --i) {
    s[i] = static_cast<char>('0' + digits % 10);
    digits /= 10;
  }
  int n = p;
  while (n > 1 && s[n - 1] == '0') --n;  // %g drops trailing zeros
  if (e < -4 || e >= p) {
    *o++ = s[0];
    if (n > 1) {
      *o++ = '.';
      for (int i = 1; i < n; ++i) *o++ = s[i];
    }
    *o++ = 'e';
    *o++ = e < 0 ? '-' : '+';
    const int a = std::abs(e);
    if (a >= 100) *o++ = static_cast<char>('0' + a / 100);
    *o++ = static_cast<char>('0' + a / 10 % 10);
    *o++ = static_cast<char>('0' + a % 10);
  } else if (e >= 0) {
    for (int i = 0; i <= e; ++i) *o++ = i < n ? s[i] : '0';
    if (n > e + 1) {
      *o++ = '.';
      for (int i = e + 1; i < n; ++i) *o++ = s[i];
    }
  } else {
    *o++ = '0';
    *o++ = '.';
    for (int i = 0; i < -e - 1; ++i) *o++ = '0';
    for (int i = 0; i < n; ++i) *o++ = s[i];
  }
  return static_cast<std::size_t>(o - b);
}

std::size_t format_number(char* b, double x, int digits) noexcept {
#if defined(MANREG_COMPACT_NUMBERS)
  return compact_number(b, x, digits);
#else
  const auto r = digits > 0 ? std::to_chars(b, b + 32, x, std::chars_format::general, digits)
                            : std::to_chars(b, b + 32, x);
  return static_cast<std::size_t>(r.ptr - b);
#endif
}

Message& Message::operator<<(std::string_view s) noexcept {
  const std::size_t n = std::min(s.size(), kSize - 1 - n_);
  if (n > 0) std::memcpy(buf_ + n_, s.data(), n);  // an empty view may hold a null pointer
  n_ += n;
  buf_[n_] = '\0';
  return *this;
}

Message& Message::operator<<(Digits d) noexcept {
  char b[32];
  return *this << std::string_view(b, format_number(b, d.x, d.n));
}

Message& Message::operator<<(Fixed f) noexcept {
#if defined(MANREG_COMPACT_NUMBERS)
  const int n = std::min(std::max(f.n, 0), 17);
  double scale = 1.0;
  for (int i = 0; i < n; ++i) scale *= 10.0;
  const double a = std::abs(f.x) * scale;
  if (!(a < 9e18)) return *this << Digits{f.x, 17};  // huge or not finite: %g
  const unsigned long long v = static_cast<unsigned long long>(std::llround(a));
  const unsigned long long unit = static_cast<unsigned long long>(scale);
  if (std::signbit(f.x)) *this << '-';
  append_unsigned(v / unit);
  if (n == 0) return *this;
  char d[20];
  unsigned long long r = v % unit;
  for (int i = n - 1; i >= 0; --i, r /= 10) d[i] = static_cast<char>('0' + r % 10);
  return *this << '.' << std::string_view(d, static_cast<std::size_t>(n));
#else
  char b[400];  // %f of 1.8e308 has 309 digits before the point
  const auto r = std::to_chars(b, b + sizeof b, f.x, std::chars_format::fixed, f.n);
  return *this << std::string_view(b, static_cast<std::size_t>(r.ptr - b));
#endif
}

Message& Message::append_unsigned(unsigned long long x) noexcept {
  char b[24];
  int i = sizeof b;
  do {
    b[--i] = static_cast<char>('0' + x % 10);
    x /= 10;
  } while (x != 0);
  return *this << std::string_view(b + i, sizeof b - static_cast<std::size_t>(i));
}

Message& Message::append_signed(long long x) noexcept {
  if (x < 0) {
    *this << '-';
    return append_unsigned(0ull - static_cast<unsigned long long>(x));
  }
  return append_unsigned(static_cast<unsigned long long>(x));
}

void copy_text(char* dst, std::size_t size, std::string_view s) noexcept {
  const std::size_t n = std::min(s.size(), size - 1);
  if (n > 0) std::memcpy(dst, s.data(), n);  // an empty view may hold a null pointer
  dst[n] = '\0';
}

ConfigError error_text(std::string_view field, double value, const Message& text,
                       ErrorCode code) noexcept {
  ConfigError e;
  e.code = code;
  e.value = value;
  copy_text(e.field, sizeof e.field, field);
  copy_text(e.message, sizeof e.message, text.view());
  return e;
}

ConfigError error(std::string_view field, double value, const char* what) noexcept {
  Message m;
  m << field << " = " << value << ": " << what;
  return error_text(field, value, m);
}

void Checker::fail(const char* field, int index, double value, const char* what) noexcept {
  if (failed()) return;
  Message name;
  name << prefix_ << field;
  if (index >= 0) name << '[' << index << ']';
  error_ = error(name.view(), value, what);
}

#if defined(MANREG_CONTROL_FLOAT)
void Checker::fail(const char* field, int index, float value, const char* what) noexcept {
  fail(field, index, static_cast<double>(value), what);
}
#endif

void Checker::require_text(bool ok, std::string_view field, double value,
                           const Message& text) noexcept {
  if (ok || failed()) return;
  Message name;
  name << prefix_ << field;
  error_ = error_text(name.view(), value, text);
}

[[noreturn]] void raise(const ConfigError& e) {
#if defined(__cpp_exceptions)
  throw std::invalid_argument(e.message);
#else
  (void)e;
  std::abort();  // the non-throwing factories check first and never get here
#endif
}

}  // namespace detail
}  // namespace MANREG_ABI
}  // namespace manreg
