#include "hal/real/step_planner.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace fovea::hal::real {
namespace {

struct Trace {
  std::vector<std::int64_t> t_ns;
  std::vector<std::int64_t> position;
};

Trace run(StepPlanner& p, std::int64_t until_ns = 100'000'000'000) {
  Trace trace;
  while (!p.at_rest() && p.next_step_ns() <= until_ns) {
    trace.t_ns.push_back(p.next_step_ns());
    p.take_step();
    trace.position.push_back(p.position_steps());
  }
  return trace;
}

// Speed between consecutive steps, steps/s, at the midpoint time (s).
std::vector<std::pair<double, double>> speeds(const Trace& trace) {
  std::vector<std::pair<double, double>> out;
  for (std::size_t i = 1; i < trace.t_ns.size(); ++i) {
    const double dt = static_cast<double>(trace.t_ns[i] - trace.t_ns[i - 1]) * 1e-9;
    out.emplace_back(static_cast<double>(trace.t_ns[i] + trace.t_ns[i - 1]) * 0.5e-9, 1.0 / dt);
  }
  return out;
}

TEST(StepPlanner, TrapezoidalProfile) {
  constexpr double kAccel = 200'000.0, kRate = 20'000.0;  // 2000 °/s², 200 °/s at 100 steps/°
  StepPlanner p(kAccel);
  p.move_to(10'000, kRate, 0);
  const Trace trace = run(p);
  ASSERT_EQ(trace.position.size(), 10'000u);
  EXPECT_EQ(p.position_steps(), 10'000);
  EXPECT_TRUE(p.at_rest());
  for (std::size_t i = 0; i < trace.position.size(); ++i)
    ASSERT_EQ(trace.position[i], static_cast<std::int64_t>(i) + 1);

  // Ideal: 0.1 s ramp up (1000 steps), 0.4 s at 20 kHz (8000 steps), 0.1 s ramp down.
  const double total_s = static_cast<double>(trace.t_ns.back()) * 1e-9;
  EXPECT_NEAR(total_s, 0.6, 0.002);
  for (const auto& [t, v] : speeds(trace)) {
    ASSERT_LE(v, kRate * 1.001) << "at t=" << t;
    if (t > 0.005 && t < 0.095) {
      ASSERT_NEAR(v, kAccel * t, 0.02 * kAccel * t) << "ramp up, t=" << t;
    } else if (t > 0.11 && t < 0.49) {
      ASSERT_NEAR(v, kRate, 0.001 * kRate) << "cruise, t=" << t;
    } else if (t > 0.505 && t < 0.595) {
      ASSERT_NEAR(v, kAccel * (total_s - t), 0.03 * kAccel * (total_s - t)) << "ramp down, t=" << t;
    }
  }
}

TEST(StepPlanner, ShortMoveIsTriangular) {
  StepPlanner p(200'000.0);
  p.move_to(-400, 20'000.0, 1'000'000);
  const Trace trace = run(p);
  EXPECT_EQ(p.position_steps(), -400);
  ASSERT_EQ(trace.t_ns.size(), 400u);
  EXPECT_GE(trace.t_ns.front(), 1'000'000);
  double peak = 0.0;
  for (const auto& [t, v] : speeds(trace)) peak = std::max(peak, v);
  // Peak sqrt(a d) = sqrt(2e5 * 400) ~ 8944 steps/s, reached half way; total 2 sqrt(d / a).
  EXPECT_NEAR(peak, 8944.0, 150.0);
  EXPECT_NEAR(static_cast<double>(trace.t_ns.back() - 1'000'000) * 1e-9,
              2.0 * std::sqrt(400.0 / 2e5), 0.002);
}

TEST(StepPlanner, RetargetMidMoveBrakesAndReverses) {
  constexpr double kAccel = 200'000.0;
  StepPlanner p(kAccel);
  p.move_to(5'000, 20'000.0, 0);
  Trace first = run(p, 150'000'000);  // cruising by now
  ASSERT_GT(p.rate_steps_s(), 19'000.0);
  p.move_to(-1'000, 20'000.0, first.t_ns.back());
  Trace second = run(p);
  EXPECT_EQ(p.position_steps(), -1'000);
  // The reversal overshoots by the stopping distance v^2 / 2a = 1000 steps, no more.
  std::int64_t farthest = 0;
  for (std::int64_t x : second.position) farthest = std::max(farthest, x);
  EXPECT_LE(farthest - first.position.back(), 1'001);
  // Deceleration never exceeds the limit: speed changes by at most a dt per step.
  std::vector<std::int64_t> t = first.t_ns;
  t.insert(t.end(), second.t_ns.begin(), second.t_ns.end());
  for (std::size_t i = 2; i < t.size(); ++i) {
    const double v1 = 1e9 / static_cast<double>(t[i - 1] - t[i - 2]);
    const double v2 = 1e9 / static_cast<double>(t[i] - t[i - 1]);
    const double dt = static_cast<double>(t[i] - t[i - 2]) * 0.5e-9;
    if (std::abs(v2 - v1) > kAccel * dt * 1.05 + 50.0) {
      // Reversal through rest restarts from zero speed; that is not an acceleration jump.
      const bool through_rest = v1 < 1'000.0 || v2 < 1'000.0;
      ASSERT_TRUE(through_rest) << "step " << i << ": " << v1 << " -> " << v2;
    }
  }
}

TEST(StepPlanner, StopBrakesWithinStoppingDistance) {
  StepPlanner p(200'000.0);
  p.move_to(1'000'000, 20'000.0, 0);
  run(p, 200'000'000);
  const std::int64_t at = p.position_steps();
  p.stop(200'000'000);
  run(p);
  EXPECT_TRUE(p.at_rest());
  EXPECT_NEAR(static_cast<double>(p.position_steps() - at), 1000.0, 2.0);  // v^2 / 2a
}

TEST(StepPlanner, RejectsBadAcceleration) { EXPECT_THROW(StepPlanner(0.0), std::invalid_argument); }

}  // namespace
}  // namespace fovea::hal::real
