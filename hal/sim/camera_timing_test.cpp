#include "hal/sim/camera_timing.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

namespace fovea::hal::sim {
namespace {

constexpr std::int64_t kMs = 1'000'000;
constexpr std::int64_t kPeriod = 33'333'333;  // 30 Hz
constexpr int kFrames = 10'000;

struct Schedule {
  std::vector<std::int64_t> delays_ns;  // of the delivered frames
  std::vector<std::int64_t> deliveries_ns;
  int dropped = 0;
};

Schedule run(const CameraTimingConfig& c) {
  CameraTiming timing(c);
  Schedule s;
  for (int k = 0; k < kFrames; ++k) {
    const std::int64_t exposure = k * kPeriod;
    const FrameTiming f = timing.next(exposure);
    if (f.dropped) {
      ++s.dropped;
      continue;
    }
    s.delays_ns.push_back(f.delivery_ns - exposure);
    s.deliveries_ns.push_back(f.delivery_ns);
  }
  return s;
}

double median_ms(std::vector<std::int64_t> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return static_cast<double>(v[v.size() / 2]) / kMs;
}

TEST(CameraTiming, DefaultsGiveTheLatencySpreadAndDropsOfARealCamera) {
  const Schedule s = run(CameraTimingConfig{});
  // 1 % of 10,000: binomial std-dev 10 frames, so +-40 is 4 sigma.
  EXPECT_NEAR(s.dropped, 100, 40);
  EXPECT_NEAR(median_ms(s.delays_ns), 40.0, 0.3);
  double sum = 0, sum2 = 0;
  for (std::int64_t d : s.delays_ns) {
    const double ms = static_cast<double>(d) / kMs;
    sum += ms;
    sum2 += ms * ms;
  }
  const double n = static_cast<double>(s.delays_ns.size());
  const double sd = std::sqrt(sum2 / n - (sum / n) * (sum / n));
  EXPECT_NEAR(sd, 5.0, 0.3);  // the frame period (33 ms) is far above the spread: no reordering
  const auto [lo, hi] = std::minmax_element(s.delays_ns.begin(), s.delays_ns.end());
  EXPECT_GE(*lo, 0);
  EXPECT_LE(*hi, (40 + 15) * kMs);  // clamped at +3 jitter
  EXPECT_GT(*hi, (40 + 10) * kMs);  // but the tail is there
}

TEST(CameraTiming, DeliversInOrderEvenWhenTheJitterExceedsTheFramePeriod) {
  CameraTimingConfig c;
  c.jitter_ns = 30 * kMs;  // a frame may be due before the previous one
  c.drop_rate = 0;
  const Schedule s = run(c);
  ASSERT_EQ(s.deliveries_ns.size(), static_cast<std::size_t>(kFrames));
  EXPECT_TRUE(std::is_sorted(s.deliveries_ns.begin(), s.deliveries_ns.end()));
  // The lower clamp at -latency: never delivered before the exposure.
  EXPECT_GE(*std::min_element(s.delays_ns.begin(), s.delays_ns.end()), 0);
  // Ordering held some frames back: without it the deliveries would not be sorted.
  CameraTiming raw(c);
  int held = 0;
  std::int64_t previous = -1;
  for (int k = 0; k < kFrames; ++k) {
    const std::int64_t d = raw.next(k * kPeriod).delivery_ns;
    if (d == previous) ++held;
    previous = d;
  }
  EXPECT_GT(held, 10);
}

TEST(CameraTiming, TheSameSeedGivesTheSameScheduleAndAnotherSeedAnother) {
  CameraTimingConfig c;
  c.seed = 7;
  const Schedule a = run(c), b = run(c);
  EXPECT_EQ(a.deliveries_ns, b.deliveries_ns);
  EXPECT_EQ(a.dropped, b.dropped);
  c.seed = 8;
  EXPECT_NE(run(c).deliveries_ns, a.deliveries_ns);
}

TEST(CameraTiming, AnIdealCameraDeliversAtTheExposure) {
  CameraTimingConfig c;
  c.latency_ns = c.jitter_ns = 0;
  c.drop_rate = 0;
  const Schedule s = run(c);
  EXPECT_EQ(s.dropped, 0);
  for (std::int64_t d : s.delays_ns) ASSERT_EQ(d, 0);
}

TEST(CameraTiming, BadConfigurationsNameTheField) {
  CameraTimingConfig c;
  c.drop_rate = 1.0;
  try {
    CameraTiming t(c);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("'drop_rate' = 1 is out of range [0, 1)"),
              std::string::npos)
        << e.what();
  }
  c = {};
  c.jitter_ns = -1;
  EXPECT_THROW(CameraTiming{c}, std::invalid_argument);
}

}  // namespace
}  // namespace fovea::hal::sim
