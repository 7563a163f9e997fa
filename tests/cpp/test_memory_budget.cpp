// The memory budget: ManeuverModel::memory predicts the heap a model holds (checked against
// the bytes and blocks the counting operator new sees, plus Eigen's malloc of P_full), and
// plan_memory picks the largest tables that fit a budget.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "manreg/controller.hpp"
#include "manreg/maneuver_model.hpp"
#include "manreg/manreg.h"
#include "test_support.hpp"

using namespace manreg;

namespace {

struct Counted {
  long bytes, blocks;
};

// The heap ManeuverModel::make holds, counted: operator new's live bytes and blocks, and
// P_full, which Eigen allocates with malloc (its size known, its alignment slack not).
Counted counted_model(const Trajectory& trajectory, const ControllerConfig& config,
                      std::shared_ptr<const ManeuverModel>& model) {
  const long bytes = manreg_test::live_bytes(), blocks = manreg_test::live_blocks();
  model = ManeuverModel::make(trajectory, config);
  const long P = static_cast<long>(model->metric().P_full.size() * sizeof(double));
  return {manreg_test::live_bytes() - bytes + P, manreg_test::live_blocks() - blocks + 1};
}

std::vector<std::pair<std::string, Trajectory>> trajectories() {
  return {
      {"circle", Trajectory::circle(Vec3(0, 0, -1), 0.5, 0.5)},
      {"line", Trajectory::line(Vec3(0, 0, -1), Vec3(3, 1, -1.5), 1.0)},
      {"lemniscate", Trajectory::lemniscate(Vec3(0, 0, -1), 1.0, 0.6, 8.0)},
      {"turn", Trajectory::turn(Vec3(0, 0, -1), 0.0, 1.2, 1.0, 3.0, 3.0, 0.5, 1.0)},
      {"figure8", Trajectory::from_crazyswarm_csv(
                      manreg_test::data_dir() +
                      "/crazyswarm2__crazyflie_examples__crazyflie_examples__data__figure8.csv")},
  };
}

}  // namespace

TEST_CASE("ManeuverModel::memory: the heap a built model holds, from the sizes alone") {
  for (const auto& entry : trajectories()) {
    // Named copies: Clang 14 cannot capture structured bindings (CAPTURE is a lambda).
    const std::string& name = entry.first;
    const Trajectory& trajectory = entry.second;
    for (const int table_size : {8, 9, 100, 128, 511, 512, 513, 1000, 0}) {
      for (const bool pid : {true, false}) {
        CAPTURE(name);
        CAPTURE(table_size);
        CAPTURE(pid);
        ControllerConfig config;
        if (!pid) config.gains = Gains::crazyflie_pd();
        config.projector.table_size = table_size;
        config.arc_length_samples = table_size == 0 ? 1024 : table_size;
        const MemoryUse predicted = ManeuverModel::memory(trajectory, config);
        std::shared_ptr<const ManeuverModel> model;
        const Counted c = counted_model(trajectory, config, model);
        // Exact but for the knot lists (sized for a jump at every piece boundary) and the
        // 16 bytes allowed for aligning P_full.
        const std::size_t pieces = trajectory.piece_durations().size();
        std::size_t capacity = 1;
        while (capacity + 1 < pieces) capacity *= 2;
        const long slack = 16 + (pieces > 1 ? static_cast<long>(8 * (capacity + pieces - 1)) : 0);
        CHECK(static_cast<long>(predicted.bytes) >= c.bytes);
        CHECK(static_cast<long>(predicted.bytes) <= c.bytes + slack);
        CHECK(static_cast<long>(predicted.blocks) >= c.blocks);
        CHECK(static_cast<long>(predicted.blocks) <= c.blocks + (pieces > 1 ? 2 : 0));
      }
    }
  }
}

TEST_CASE("plan_memory: the largest tables within the budget, and their spacing") {
  for (const auto& entry : trajectories()) {
    // Named copies: Clang 14 cannot capture structured bindings (CAPTURE is a lambda).
    const std::string& name = entry.first;
    const Trajectory& trajectory = entry.second;
    for (const std::size_t budget : {4'000u, 12'000u, 24'000u, 65'536u, 1'000'000u}) {
      CAPTURE(name);
      CAPTURE(budget);
      const ControllerConfig config;
      const MemoryPlan plan = ManeuverModel::plan_memory(trajectory, config, budget);
      if (!plan.fits) {
        CHECK(plan.table_size == 8);  // the smallest does not fit either
        CHECK(plan.use.total() > budget);
        continue;
      }
      CHECK(plan.use.total() <= budget);
      CHECK(plan.table_size >= 8);
      CHECK(plan.table_size <= 2000);
      if (plan.table_size < 2000)  // one more sample is over (bisection's boundary)
        CHECK(ManeuverModel::memory(
                  trajectory,
                  MemoryPlan{true, plan.table_size + 1, std::min(1024, plan.table_size), 0, 0, {}}
                      .applied(config))
                  .total() > budget);
      const double T = trajectory.duration();
      CHECK(
          plan.table_spacing ==
          doctest::Approx(trajectory.periodic() ? T / plan.table_size : T / (plan.table_size - 1)));
      if (trajectory.periodic()) {
        CHECK(plan.arc_length_spacing == 0.0);
      } else {
        CHECK(plan.arc_length_samples == std::min(1024, plan.table_size - 1));
        CHECK(plan.arc_length_spacing == doctest::Approx(T / plan.arc_length_samples));
      }
      // What the model holds, counted, with newlib's per-block overhead allowance.
      std::shared_ptr<const ManeuverModel> model;
      const Counted c = counted_model(trajectory, plan.applied(config), model);
      CHECK(static_cast<std::size_t>(c.bytes + 16 * c.blocks) <= budget);
      CHECK(model->projector().table_size() == plan.table_size);
      CHECK(model->projector().table_spacing() == doctest::Approx(plan.table_spacing));
      CHECK(model->projector().uniqueness_tube().c_star >= 0.0);  // 0 with rest points
    }
  }
}

TEST_CASE("arc_length_samples: the arrival table at any size, validated") {
  const Trajectory turn = Trajectory::turn(Vec3(0, 0, -1), 0.0, 1.2, 1.0, 3.0, 3.0, 0.5, 1.0);
  const ArcLengthTable fine(turn, 100000), coarse(turn, 64);
  // Linear interpolation of s(tau) on spacing h is within h^2 / 8 max |s''| <= h^2 / 8 max |a|.
  double a_max = 0.0;
  for (double tau = 0.0; tau <= turn.duration(); tau += 1e-3) {
    FlatOutput f;
    turn.evaluate(tau, f);
    a_max = std::max(a_max, f.a.norm());
  }
  const double h = turn.duration() / 64;
  for (double tau = 0.0; tau <= turn.duration(); tau += 0.137)
    CHECK(std::abs(coarse.remaining_length(tau) - fine.remaining_length(tau)) <=
          1.01 * h * h / 8 * a_max + 1e-9);
  CHECK(coarse.remaining_length(turn.duration()) == 0.0);
  ControllerConfig config;
  config.arc_length_samples = 1;
  CHECK(std::string(config.check().what()) ==
        "ControllerConfig.arc_length_samples = 1: must be in [2, 10000000]");
}

TEST_CASE("C API: memory_budget sizes the tables, and a budget too small is an error") {
  const std::string path =
      manreg_test::data_dir() +
      "/crazyswarm2__crazyflie_examples__crazyflie_examples__data__figure8.csv";
  const Trajectory figure8 = Trajectory::from_crazyswarm_csv(path);
  // The figure8's rows, rebuilt from the trajectory (NED back to z-up) for the C API.
  std::vector<double> rows;
  const auto& d = figure8.piece_durations();
  const auto& c = figure8.piece_coefficients();
  const double sign[4] = {1.0, -1.0, -1.0, -1.0};
  for (std::size_t i = 0; i < d.size(); ++i) {
    rows.push_back(d[i]);
    for (int ch = 0; ch < 4; ++ch)
      for (int k = 0; k < 8; ++k) rows.push_back(sign[ch] * c[(i * 4 + ch) * 10 + k]);
  }
  manreg_config config;
  manreg_config_init(&config);
  CHECK(config.memory_budget == 0);
  config.memory_budget = 24'000;
  manreg_controller* controller = nullptr;
  manreg_error error;
  const long bytes = manreg_test::live_bytes();
  REQUIRE(manreg_controller_create(rows.data(), d.size(), &config, &controller, &error) ==
          MANREG_OK);
  const long held = manreg_test::live_bytes() - bytes;  // plus the C handle, minus P_full
  ControllerConfig cc;
  const MemoryPlan plan = ManeuverModel::plan_memory(figure8, cc, 24'000);
  CHECK(plan.fits);
  CHECK(held <= static_cast<long>(plan.use.bytes + sizeof(Controller) + 256));
  manreg_controller_destroy(controller);
  config.memory_budget = 1'000;
  CHECK(manreg_controller_create(rows.data(), d.size(), &config, &controller, &error) ==
        MANREG_ERROR_BAD_CONFIG);
  CHECK(controller == nullptr);
  CHECK(std::string(error.message).rfind("config.memory_budget = 1000: below the smallest", 0) ==
        0);
}
