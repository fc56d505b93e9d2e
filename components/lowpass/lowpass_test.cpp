#include "lowpass/lowpass.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <string>

namespace fovea::lowpass {
namespace {

constexpr std::int64_t kMs = 1'000'000;

TEST(LowPass, RejectsABadTimeConstantByName) {
  try {
    LowPass f(-0.1);
    FAIL() << "accepted -0.1";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("'time_constant_s' = -0.1 is out of range [0, 10000]"),
              std::string::npos)
        << e.what();
  }
  EXPECT_THROW(LowPass(std::nan("")), std::invalid_argument);
}

TEST(LowPass, StepReachesOneMinusOneOverEAfterOneTimeConstant) {
  LowPass f(0.2);
  f.update(0.0, 0);
  EXPECT_TRUE(f.initialised());
  double y = 0.0;
  for (int k = 0; k < 200; ++k) y = f.update(1.0, kMs);
  EXPECT_NEAR(y, 1.0 - std::exp(-1.0), 1e-12);
}

TEST(LowPass, ResultDoesNotDependOnTheStepSize) {
  LowPass coarse(0.05), fine(0.05);
  coarse.reset(2.0);
  fine.reset(2.0);
  coarse.update(-1.0, 40 * kMs);
  for (int k = 0; k < 4; ++k) fine.update(-1.0, 10 * kMs);
  EXPECT_NEAR(coarse.value(), fine.value(), 1e-12);
  EXPECT_LT(coarse.value(), 2.0);
}

TEST(LowPass, FirstSampleInitialisesZeroTauPassesAndBadInputsHold) {
  LowPass f(1.0);
  EXPECT_DOUBLE_EQ(f.update(5.0, 33 * kMs), 5.0);
  EXPECT_DOUBLE_EQ(f.update(std::nan(""), 33 * kMs), 5.0);
  EXPECT_DOUBLE_EQ(f.update(7.0, 0), 5.0);
  EXPECT_DOUBLE_EQ(f.update(7.0, -kMs), 5.0);
  f.clear();
  EXPECT_DOUBLE_EQ(f.update(-3.0, 33 * kMs), -3.0);
  LowPass pass(0.0);
  pass.update(1.0, kMs);
  EXPECT_DOUBLE_EQ(pass.update(9.0, kMs), 9.0);
}

}  // namespace
}  // namespace fovea::lowpass
