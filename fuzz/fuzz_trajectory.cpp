// The trajectory factories on fuzzed arguments: each accepts or throws std::invalid_argument;
// an accepted curve evaluates finite (within kMaxMagnitude) at any tau, including NaN and inf.
#include "fuzz_support.hpp"
#include "manreg/vehicle.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  FuzzedDataProvider in(data, size);
  const auto t = manreg_fuzz::trajectory(in);
  if (!t) return 0;
  MANREG_FUZZ_CHECK(std::isfinite(t->duration()) && t->duration() > 0.0);
  for (int i = -1; i <= 33; ++i) manreg_fuzz::check_evaluation(*t, t->duration() * i / 32.0);
  const manreg::VehicleParams vehicle;
  while (in.remaining_bytes() > 0) {
    const double tau = manreg_fuzz::any_double(in);
    manreg_fuzz::check_evaluation(*t, tau);
    const manreg::AttitudeCommand u = t->input(vehicle, tau);
    MANREG_FUZZ_CHECK(std::isfinite(u.thrust) && std::isfinite(u.roll) && std::isfinite(u.pitch) &&
                      std::isfinite(u.yaw_rate));
  }
  return 0;
}
