// The Crazyswarm CSV parser on arbitrary text: it accepts or throws std::invalid_argument,
// and what it accepts evaluates finite everywhere.
#include <string>

#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const manreg::Trajectory t =
        manreg::Trajectory::from_crazyswarm_text(text, manreg::Vec3::Zero(), INFINITY);
    MANREG_FUZZ_CHECK(std::isfinite(t.duration()) && t.duration() > 0.0);
    for (int i = -1; i <= 65; ++i) manreg_fuzz::check_evaluation(t, t.duration() * i / 64.0);
    for (double d : t.piece_durations()) manreg_fuzz::check_evaluation(t, d);
  } catch (const std::invalid_argument&) {
  }
  return 0;
}
