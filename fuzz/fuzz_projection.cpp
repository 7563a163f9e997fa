// The projector on fuzzed trajectories and queries: project_global, project_warm and
// project_after never crash; a status other than invalid_input comes with a finite tau and
// cost. Queries are within 1e6 of the origin unless MANREG_FUZZ_EXTREME is set (then any
// double: the cost of |z| above 1e154 overflows, see the report to the projector's owner).
#include <cstdlib>

#include "fuzz_support.hpp"
#include "manreg/gains.hpp"
#include "manreg/projection.hpp"

namespace {

bool extreme() {
  static const bool on = std::getenv("MANREG_FUZZ_EXTREME") != nullptr;
  return on;
}

void check(const manreg::ProjectionResult& r) {
  if (r.status == manreg::ProjectionStatus::invalid_input) return;
  MANREG_FUZZ_CHECK(std::isfinite(r.tau));
  MANREG_FUZZ_CHECK(std::isfinite(r.cost) && r.cost >= 0.0);
  MANREG_FUZZ_CHECK(std::isfinite(r.gradient));
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  FuzzedDataProvider in(data, size);
  const auto t = manreg_fuzz::trajectory(in);
  if (!t) return 0;
  manreg::ProjectorOptions options;
  // Mostly small tables: a default-size table costs tens of ms to build under the
  // sanitizers, which would leave a few hundred runs in a smoke test.
  options.table_size = in.ConsumeIntegralInRange<int>(0, 15) == 0
                           ? in.ConsumeIntegralInRange<int>(0, 4096)
                           : in.ConsumeIntegralInRange<int>(8, 128);
  if (in.ConsumeBool()) options.warm_window = std::abs(manreg_fuzz::moderate(in, 1.0));
  static const manreg::Mat7 P = manreg::lyapunov_metric(manreg::Gains::crazyflie_pd()).P_z;
  std::optional<manreg::Projector> projector;
  try {
    options.validate();
    projector.emplace(*t, P, options);
  } catch (const std::invalid_argument&) {
    return 0;
  }
  double tau_prev = 0.0;
  for (int query = 0; query < 8 && in.remaining_bytes() > 0; ++query) {
    manreg::Vec7 z;
    for (int i = 0; i < 7; ++i) {
      const double x = manreg_fuzz::moderate(in, 3.0);
      z[i] = extreme() || !(std::abs(x) > 1e6) ? x : std::copysign(1e6, x);
    }
    const double hint = manreg_fuzz::moderate(in, t->duration());
    const manreg::ProjectionResult g = projector->project_global(z, hint);
    check(g);
    check(projector->project_warm(z, tau_prev));
    check(projector->project_after(z, manreg_fuzz::moderate(in, t->duration())));
    if (g.status != manreg::ProjectionStatus::invalid_input) tau_prev = g.tau;
    if (in.ConsumeBool()) tau_prev = manreg_fuzz::moderate(in, t->duration());
  }
  return 0;
}
