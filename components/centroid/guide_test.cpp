#include "centroid/guide.hpp"

#include <gtest/gtest.h>

#include <stdexcept>
#include <string>

namespace fovea::centroid {
namespace {

TargetPx at(double x_px, double y_px) { return {true, x_px, y_px, 1000.0, 0.7}; }
const TargetPx kNone{};

TEST(GuideConfig, RejectsOutOfRangeParametersByName) {
  try {
    Guide g(GuideConfig{.agree_px = 0.0});
    FAIL() << "accepted agree_px = 0";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("'agree_px' = 0 is out of range (0, 1e4]"),
              std::string::npos)
        << e.what();
  }
  EXPECT_THROW(Guide(GuideConfig{.coast_frames = -1}), std::invalid_argument);
}

// The mask's centroid is published while it agrees with the guide; where it marks something
// else (another depth, a distractor winning the largest cluster) the guide's estimate is.
TEST(Guide, TheMasksCentroidIsPublishedWhileItAgreesWithTheGuide) {
  Guide g(GuideConfig{.agree_px = 12.0});
  EXPECT_EQ(g.choose(at(3, -4), at(0, 0)), Source::zdf);  // 5 px apart
  EXPECT_EQ(g.choose(at(11.9, 0), at(0, 0)), Source::zdf);
  EXPECT_EQ(g.choose(at(60, 30), at(2, 1)), Source::guide);  // the mask holds another object
  EXPECT_EQ(g.choose(kNone, at(2, 1)), Source::guide);       // or nothing
  EXPECT_EQ(g.choose(at(150, 0), at(150, 5)), Source::zdf);  // a jump both see
}

// Acquisition from a start that fixates nothing: the mask marks whatever lies at the eyes' depth
// (here the background, 120 px off); the guide found the target and the head saccades to it.
TEST(Guide, AcquisitionFollowsTheGuideUntilTheMaskHoldsTheTarget) {
  Guide g(GuideConfig{});
  EXPECT_EQ(g.choose(at(-120, 40), kNone), Source::none);  // nothing found yet: not valid
  EXPECT_EQ(g.choose(at(-120, 40), at(90, 60)), Source::guide);
  EXPECT_EQ(g.choose(at(-10, 80), at(6, 2)), Source::guide);  // landed; the eyes not yet verged
  EXPECT_EQ(g.choose(at(4, 1), at(6, 2)), Source::zdf);
}

// A guide that is briefly unsure (an occluder crossing) leaves the mask's centroid alone for at
// most coast_frames images, and only while it stays where it was.
TEST(Guide, WithoutTheGuideTheMaskGoesOnAloneForCoastFramesWhereItWas) {
  Guide g(GuideConfig{.agree_px = 12.0, .coast_frames = 3});
  ASSERT_EQ(g.choose(at(0, 0), at(1, 0)), Source::zdf);
  EXPECT_EQ(g.choose(at(4, 0), kNone), Source::zdf);
  EXPECT_EQ(g.choose(at(8, 0), kNone), Source::zdf);  // 4 px from the last one published
  EXPECT_EQ(g.choose(at(12, 0), kNone), Source::zdf);
  EXPECT_EQ(g.choose(at(12, 0), kNone), Source::none);  // the fourth image without the guide
  EXPECT_EQ(g.choose(at(12, 0), kNone), Source::none);  // lost until the guide finds it
  EXPECT_EQ(g.choose(at(12, 0), at(10, 0)), Source::zdf);

  Guide jumped(GuideConfig{.agree_px = 12.0, .coast_frames = 3});
  ASSERT_EQ(jumped.choose(at(0, 0), at(1, 0)), Source::zdf);
  EXPECT_EQ(jumped.choose(at(30, 0), kNone), Source::none);  // the mask moved to something else

  Guide guided(GuideConfig{.agree_px = 12.0, .coast_frames = 3});
  ASSERT_EQ(guided.choose(at(80, 0), at(0, 0)), Source::guide);
  EXPECT_EQ(guided.choose(at(0, 0), kNone), Source::none);  // it did not hold the target
}

TEST(Guide, ResetForgetsTheHistory) {
  Guide g(GuideConfig{});
  ASSERT_EQ(g.choose(at(0, 0), at(0, 0)), Source::zdf);
  g.reset();
  EXPECT_EQ(g.choose(at(0, 0), kNone), Source::none);
  EXPECT_STREQ(to_string(Source::zdf), "zdf");
  EXPECT_STREQ(to_string(Source::guide), "guide");
  EXPECT_STREQ(to_string(Source::none), "none");
}

}  // namespace
}  // namespace fovea::centroid
