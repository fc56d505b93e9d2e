// The patch tracker on real photographs from opencv-doc, moved by known amounts.
#include "patch_tracker/patch_tracker.hpp"

#include "finder/finder.hpp"
#include "hal/sim/scenario.hpp"
#include "hal/sim/scenario_suite.hpp"
#include "hal/sim/sim_head_motors.hpp"
#include "hal/sim/sim_stereo_camera.hpp"
#include "suite_scene.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <numbers>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <stdexcept>
#include <string>
#include <tuple>
#include <vector>

namespace fovea::patch_tracker {
namespace {

// Grey levels of noise that leave a 160 px crop of baboon.jpg matching its own template just above
// min_score (0.7).
constexpr double kLookAlikeNoise = 32.0;

cv::Mat photo(const std::string& name) {
  cv::Mat m = cv::imread(std::string(FOVEA_OPENCV_DATA) + "/" + name, cv::IMREAD_COLOR);
  EXPECT_FALSE(m.empty()) << name;
  cv::resize(m, m, cv::Size(640, 480), 0, 0, cv::INTER_AREA);
  return m;
}

// The image with its content moved by (dx, dy) px (bilinear for fractions).
cv::Mat moved(const cv::Mat& image, double dx, double dy) {
  const cv::Matx23d t(1, 0, dx, 0, 1, dy);
  cv::Mat out;
  cv::warpAffine(image, out, t, image.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
  return out;
}

TEST(PatchTracker, FindsTheFixatedPatchWhereverItMoved) {
  const cv::Mat baboon = photo("baboon.jpg");
  for (const auto& [dx, dy] :
       {std::pair{0.0, 0.0}, {7.0, -3.0}, {-20.0, 15.0}, {2.4, -1.7}, {-0.6, 0.3}, {25.5, 25.5}}) {
    PatchTracker t(Config{});
    const Result first = t.track(baboon, baboon);
    EXPECT_TRUE(first.valid && first.acquired);
    EXPECT_EQ(first.x_px, 0.0);
    const cv::Mat m = moved(baboon, dx, dy);
    const Result r = t.track(m, m);
    ASSERT_TRUE(r.valid) << dx << ", " << dy;
    EXPECT_FALSE(r.acquired);
    EXPECT_EQ(r.eyes, 2);
    EXPECT_GT(r.score, 0.9);
    EXPECT_NEAR(r.x_px, dx, 0.2) << dx << ", " << dy;
    EXPECT_NEAR(r.y_px, dy, 0.2) << dx << ", " << dy;
  }
}

TEST(PatchTracker, GivesTheMeanOfBothEyesAndWorksOnGrey) {
  cv::Mat fruits;
  cv::cvtColor(photo("fruits.jpg"), fruits, cv::COLOR_BGR2GRAY);
  PatchTracker t(Config{});
  // Each eye keeps its own template: a right eye verged elsewhere sees its own patch.
  const cv::Mat right0 = moved(fruits, -12.0, 0.0);
  ASSERT_TRUE(t.track(fruits, right0).acquired);
  const Result r = t.track(moved(fruits, 4.0, 2.0), moved(right0, 6.0, 2.0));
  ASSERT_TRUE(r.valid);
  EXPECT_NEAR(r.x_px, 5.0, 0.15);
  EXPECT_NEAR(r.y_px, 2.0, 0.15);
  EXPECT_NEAR(r.disparity_px, -2.0, 0.15);  // x_left - x_right of the patch's point
  EXPECT_GT(r.weaker_score, 0.9);
}

TEST(PatchTracker, DropsAnEyeWhoseMatchMovedUnlikeTheOthers) {
  // One object moves alike in both eyes. Here the right eye's view moved 25 px further than the
  // left's (what an occluder crossing one eye first, or a look-alike, gives), and matched a little
  // worse (noise): it is dropped, not averaged in.
  const cv::Mat baboon = photo("baboon.jpg");
  PatchTracker t(Config{});
  ASSERT_TRUE(t.track(baboon, baboon).acquired);
  cv::Mat right = moved(baboon, 30.0, 0.0), noise(right.size(), right.type());
  cv::randn(noise, cv::Scalar::all(0), cv::Scalar::all(12));
  right += noise;
  const Result r = t.track(moved(baboon, 5.0, 0.0), right);
  ASSERT_TRUE(r.valid);
  EXPECT_EQ(r.eyes, 1);
  EXPECT_NEAR(r.x_px, 5.0, 0.2);
  EXPECT_TRUE(std::isnan(r.disparity_px));
  // Moving alike (5 and 9 px: a step in depth between two pairs), both are kept.
  PatchTracker u(Config{});
  ASSERT_TRUE(u.track(baboon, baboon).acquired);
  const Result both = u.track(moved(baboon, 5.0, 0.0), moved(baboon, 9.0, 0.0));
  EXPECT_EQ(both.eyes, 2);
  EXPECT_NEAR(both.disparity_px, -4.0, 0.2);
}

TEST(PatchTracker, FollowsAPatchFarBeyondTheSearchRadiusFrameByFrame) {
  const cv::Mat baboon = photo("baboon.jpg");
  Config c;
  c.search_px = 12;
  PatchTracker t(c);
  ASSERT_TRUE(t.track(baboon, baboon).acquired);
  for (int k = 1; k <= 15; ++k) {  // 5 px right and 3 px up per frame, 75 px in all
    const cv::Mat m = moved(baboon, 5.0 * k, -3.0 * k);
    const Result r = t.track(m, m);
    ASSERT_TRUE(r.valid) << k;
    EXPECT_NEAR(r.x_px, 5.0 * k, 0.2) << k;
    EXPECT_NEAR(r.y_px, -3.0 * k, 0.2) << k;
  }
}

// The content scaled by s about the image centre, then moved by (dx, dy).
cv::Mat scaled(const cv::Mat& image, double s, double dx, double dy) {
  const double cx = (image.cols - 1) / 2.0, cy = (image.rows - 1) / 2.0;
  const cv::Matx23d t(s, 0, (1 - s) * cx + dx, 0, s, (1 - s) * cy + dy);
  cv::Mat out;
  cv::warpAffine(image, out, t, image.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
  return out;
}

TEST(PatchTracker, ATargetComingNearerIsFollowedByResizingTheTemplate) {
  const cv::Mat baboon = photo("baboon.jpg");
  const auto run = [&](double rescale_below) {
    Config c;
    c.rescale_below = rescale_below;
    PatchTracker t(c);
    EXPECT_TRUE(t.track(baboon, baboon).acquired);
    int rescaled = 0;
    double worst_px = 0.0, last_score = 0.0;
    for (int k = 1; k <= 20; ++k) {  // 3 % larger and (1, -0.5) px further each frame: 1.8x
      const double s = std::pow(1.03, k);
      const cv::Mat m = scaled(baboon, s, 1.0 * k, -0.5 * k);
      const Result r = t.track(m, m);
      if (!r.valid) return std::tuple{-1.0, rescaled, r.score};
      rescaled += r.rescaled;
      worst_px = std::max(worst_px, std::hypot(r.x_px - 1.0 * k, r.y_px + 0.5 * k));
      last_score = r.score;
    }
    return std::tuple{worst_px, rescaled, last_score};
  };
  const auto [worst_px, rescaled, score] = run(Config{}.rescale_below);
  EXPECT_GE(worst_px, 0.0) << "lost";
  EXPECT_LT(worst_px, 1.0);
  EXPECT_GT(rescaled, 5);
  EXPECT_GT(score, 0.85);
  // A template of fixed size loses the target well before it has grown 1.8 times.
  const auto [fixed_worst_px, fixed_rescaled, fixed_score] = run(0.0);
  std::cout << "grown 1.8x: worst error " << worst_px << " px after " << rescaled
            << " resizings (score " << score << "); fixed size: " << fixed_worst_px
            << " px (-1: lost), score " << fixed_score << "\n";
  EXPECT_EQ(fixed_rescaled, 0);
  EXPECT_TRUE(fixed_worst_px < 0.0 || fixed_worst_px > 2.0 * worst_px)
      << fixed_worst_px << " px, score " << fixed_score;
}

TEST(PatchTracker, ATargetGoingAwayIsFollowedDownToAQuarterOfItsTemplate) {
  // 3 % smaller each frame, to 0.3 of the size at acquisition (a target taken at 0.5 m gone to
  // 1.7 m): the template shrinks past half its acquired size (the old limit) and keeps it.
  const cv::Mat baboon = photo("baboon.jpg");
  PatchTracker t(Config{});
  ASSERT_TRUE(t.track(baboon, baboon).acquired);
  double worst_px = 0.0;
  Result r;
  for (int k = 1; k <= 40; ++k) {
    const double s = std::pow(0.97, k);
    r = t.track(scaled(baboon, s, 0.0, 0.0), scaled(baboon, s, 0.0, 0.0));
    ASSERT_TRUE(r.valid) << "lost at scale " << s;
    worst_px = std::max(worst_px, std::hypot(r.x_px, r.y_px));
  }
  std::cout << "shrunk to 0.30: worst error " << worst_px << " px, score " << r.score << "\n";
  EXPECT_LT(worst_px, 1.0);
  EXPECT_GT(r.score, 0.85);
}

TEST(PatchTracker, AJumpedTargetAtItsOwnDepthNeedsOnlyMinScore) {
  // The whole-image search after a jump: a find at the target's last disparity needs min_score,
  // a find elsewhere in depth redetect_min_score. The thresholds are set around what a blurred
  // view of the jumped target scores, so that only the disparity decides.
  const cv::Mat baboon = photo("baboon.jpg");
  cv::Mat blurred;
  cv::GaussianBlur(baboon, blurred, cv::Size(0, 0), 2.0);
  Config c;
  c.min_score = 0.5;
  c.redetect_min_score = 0.995;
  c.perspective = false;  // a photograph moved, not a view
  PatchTracker same(c);
  ASSERT_TRUE(same.track(baboon, baboon).acquired);
  ASSERT_NEAR(same.track(baboon, baboon).disparity_px, 0.0, 0.1);  // its depth, seen by both
  const Result found = same.track(moved(blurred, 120.0, 60.0), moved(blurred, 122.0, 60.0));
  ASSERT_TRUE(found.valid);
  EXPECT_TRUE(found.redetected);
  EXPECT_LT(found.weaker_score, c.redetect_min_score);
  EXPECT_NEAR(found.x_px, 121.0, 0.5);
  // The same view 20 px nearer in the right eye: another depth, and not good enough for it.
  PatchTracker other(c);
  ASSERT_TRUE(other.track(baboon, baboon).acquired);
  ASSERT_TRUE(other.track(baboon, baboon).valid);
  const Result lost = other.track(moved(blurred, 120.0, 60.0), moved(blurred, 100.0, 60.0));
  EXPECT_FALSE(lost.valid);
}

TEST(PatchTracker, ATargetComingNearerThanHalfItsDistanceIsTakenAgainAtItsNewSize) {
  // 3 % larger each frame to 2.8x (2 m to 0.7 m): past twice the patch as acquired the template
  // is taken again where it matched, and the target stays found where it is.
  const cv::Mat baboon = photo("baboon.jpg");
  Config c;
  c.patch_px = 32;
  PatchTracker t(c);
  ASSERT_TRUE(t.track(baboon, baboon).acquired);
  double worst_px = 0.0;
  Result r;
  int k = 1;
  for (; std::pow(1.03, k) < 2.8; ++k) {
    const cv::Mat m = scaled(baboon, std::pow(1.03, k), 0.5 * k, 0.0);
    r = t.track(m, m);
    ASSERT_TRUE(r.valid) << "lost at scale " << std::pow(1.03, k);
    worst_px = std::max(worst_px, std::hypot(r.x_px - 0.5 * k, r.y_px));
  }
  std::cout << "grown 2.8x from a 32 px patch: worst error " << worst_px << " px, score " << r.score
            << "\n";
  EXPECT_LT(worst_px, 1.5);
  EXPECT_GT(r.score, 0.8);
}

TEST(PatchTracker, ATargetThatSteppedInDepthIsFoundAtTheDisparityItsSizeSays) {
  // A jump with a depth step that doubles the target: with the eyes verged at 10 deg its
  // disparity moves by about f v (2 - 1) = 93 px, beyond the 48 px a find at the same size may
  // stray, but what its size says. Without the vergence (no Gaze) the same find is refused.
  const cv::Mat baboon = photo("baboon.jpg");
  const Gaze verged{5.0, -5.0, 0.0};
  const double shift = 534.0 * 10.0 * std::numbers::pi / 180.0;  // f v (s - 1), s = 2
  const cv::Mat left = scaled(baboon, 2.0, 150.0, 20.0);
  const cv::Mat right = scaled(baboon, 2.0, 150.0 - shift, 20.0);
  PatchTracker t(Config{});
  ASSERT_TRUE(t.track(baboon, baboon, &verged).acquired);
  ASSERT_TRUE(t.track(baboon, baboon, &verged).valid);
  const Result r = t.track(left, right, &verged);
  ASSERT_TRUE(r.valid);
  EXPECT_TRUE(r.redetected);
  EXPECT_NEAR(r.disparity_px, shift, 1.0);
  EXPECT_NEAR(r.x_px, 150.0 - shift / 2.0, 1.0);
  PatchTracker blind(Config{});
  ASSERT_TRUE(blind.track(baboon, baboon).acquired);
  ASSERT_TRUE(blind.track(baboon, baboon).valid);
  EXPECT_FALSE(blind.track(left, right).valid);
}

TEST(PatchTracker, OneEyesWeakMatchDoesNotHoldTheTargetWhereItWas) {
  // After a jump the left eye finds a degraded look-alike where the target was (its match just
  // above min_score), the right eye nothing there: the whole image is searched all the same, and
  // the target is found where it went, in both eyes.
  const cv::Mat baboon = photo("baboon.jpg"), building = photo("building.jpg");
  const cv::Rect crop(240, 160, 160, 160);  // around the image centre, where the template is
  PatchTracker t(Config{});
  ASSERT_TRUE(t.track(baboon, baboon).acquired);
  ASSERT_TRUE(t.track(baboon, baboon).valid);
  cv::Mat left = building.clone(), right = building.clone();
  baboon(crop).copyTo(left(crop + cv::Point(150, 40)));
  baboon(crop).copyTo(right(crop + cv::Point(150, 40)));
  cv::Mat look_alike = baboon(crop).clone(), noise(crop.size(), CV_16SC3);
  cv::RNG rng(7);
  rng.fill(noise, cv::RNG::NORMAL, 0, kLookAlikeNoise);
  cv::Mat wide;
  look_alike.convertTo(wide, CV_16SC3);
  wide += noise;
  wide.convertTo(look_alike, CV_8UC3);
  look_alike.copyTo(left(crop));
  // What the left eye alone sees where the target was: a valid match, but a weak one.
  Config no_search;
  no_search.redetect = false;
  PatchTracker alone(no_search);
  ASSERT_TRUE(alone.track(baboon, baboon).acquired);
  const Result held = alone.track(left, right);
  ASSERT_TRUE(held.valid);
  EXPECT_EQ(held.eyes, 1);
  EXPECT_LT(std::hypot(held.x_px, held.y_px), 2.0);
  EXPECT_LT(held.score, no_search.redetect_min_score);
  const Result r = t.track(left, right);
  ASSERT_TRUE(r.valid);
  EXPECT_TRUE(r.redetected);
  EXPECT_EQ(r.eyes, 2);
  EXPECT_NEAR(r.x_px, 150.0, 0.5);
  EXPECT_NEAR(r.y_px, 40.0, 0.5);
}

TEST(PatchTracker, LosesAPatchThatIsGoneAndTakesANewTemplateLater) {
  const cv::Mat baboon = photo("baboon.jpg");
  const cv::Mat building = photo("building.jpg");
  Config c;
  c.reacquire_frames = 3;
  c.forget_frames = 2;
  c.perspective = false;  // photographs, not views
  PatchTracker t(c);
  ASSERT_TRUE(t.track(baboon, baboon).acquired);
  for (int k = 0; k < 5; ++k) {
    const Result r = t.track(building, building);
    EXPECT_FALSE(r.valid) << k;
    EXPECT_LT(r.score, c.min_score);
    EXPECT_EQ(t.lost(), k >= 2 && k < 4) << k;  // lost after 3 misses, forgotten after 5
  }
  const Result again = t.track(building, building);
  EXPECT_TRUE(again.valid && again.acquired);
  const Result r = t.track(moved(building, 3.0, 0.0), moved(building, 3.0, 0.0));
  ASSERT_TRUE(r.valid);
  EXPECT_NEAR(r.x_px, 3.0, 0.15);
}

// A square crop of a photograph pasted centred at `at` px from the image centre in the left eye
// and `disparity` px further left in the right, in the eyes `in` says.
struct Pasted {
  const cv::Mat* photo;
  int side;
  cv::Point at;
  int disparity;
  enum Eyes { both, left_only, right_only } in = both;
};
// A pair of `background` (at disparity 0) with `objects` pasted in order.
void paste_pair(const cv::Mat& background, std::initializer_list<Pasted> objects, cv::Mat& left,
                cv::Mat& right) {
  left = background.clone();
  right = background.clone();
  for (const Pasted& o : objects) {
    cv::Mat crop;
    cv::resize((*o.photo)(cv::Rect(160, 80, 320, 320)), crop, cv::Size(o.side, o.side), 0, 0,
               cv::INTER_AREA);
    const cv::Point tl = cv::Point(320 - o.side / 2, 240 - o.side / 2) + o.at;
    if (o.in != Pasted::right_only) crop.copyTo(left(cv::Rect(tl, crop.size())));
    if (o.in != Pasted::left_only) {
      crop.copyTo(right(cv::Rect(tl - cv::Point(o.disparity, 0), crop.size())));
    }
  }
}

// Issue 10, seed 11's suite scenario 015 on the system clock: a target hidden long enough to be
// lost is looked for at a search's candidates, and only one that looks like it at its depth is
// taken: not the nearer occluder that hid it (the nearest, which the acquisition's policy takes),
// and the target at the size its new distance gives (twice as near: twice the template).
TEST(PatchTracker, ALostTargetIsTakenAgainOnlyAtACandidateThatLooksLikeIt) {
  const cv::Mat building = photo("building.jpg");
  const cv::Mat baboon = photo("baboon.jpg");
  const cv::Mat fruits = photo("fruits.jpg");
  const auto pair = [&](std::initializer_list<Pasted> objects, cv::Mat& left, cv::Mat& right) {
    paste_pair(building, objects, left, right);
  };
  Config c;
  c.acquire_at_centre = false;
  c.perspective = false;  // pasted photographs, not views
  const Gaze parallel;    // the eyes' axes parallel: a disparity of d px is a vergence of d / f
  cv::Mat left, right;
  pair({{&baboon, 96, {0, 0}, 20}}, left, right);
  PatchTracker t(c);
  ASSERT_TRUE(t.acquire(left, right, Seed{0.5, 0.5, -19.5, 0.5, 48}, &parallel).valid);
  ASSERT_TRUE(t.track(left, right, &parallel).valid);
  EXPECT_FALSE(t.reacquire(left, right, Seed{0.5, 0.5, -19.5, 0.5, 48}, &parallel).valid)
      << "not lost";
  pair({}, left, right);
  for (int k = 0; k < c.reacquire_frames; ++k) EXPECT_FALSE(t.track(left, right, &parallel).valid);
  ASSERT_TRUE(t.lost());
  // Twice as near (disparity 40, twice the size) elsewhere, and a nearer occluder.
  pair({{&baboon, 192, {100, 40}, 40}, {&fruits, 160, {-150, -60}, 70}}, left, right);
  const Result occluder =
      t.reacquire(left, right, Seed{-149.5, -59.5, -219.5, -59.5, 80}, &parallel);
  EXPECT_FALSE(occluder.valid);
  EXPECT_TRUE(t.lost());
  const Result r = t.reacquire(left, right, Seed{100.5, 40.5, 60.5, 40.5, 96}, &parallel);
  ASSERT_TRUE(r.valid);
  EXPECT_TRUE(r.redetected);
  EXPECT_FALSE(t.lost());
  EXPECT_NEAR(r.x_px, 80.5, 1.0);  // the template's centre: the object's, the mean of both eyes
  EXPECT_NEAR(r.y_px, 40.5, 1.0);
  EXPECT_NEAR(r.disparity_px, 40.0, 1.0);
  EXPECT_GT(r.weaker_score, 0.9) << "at the size its distance gives";
  // Then tracked from there, at that size.
  pair({{&baboon, 192, {103, 42}, 40}, {&fruits, 160, {-150, -60}, 70}}, left, right);
  const Result next = t.track(left, right, &parallel);
  ASSERT_TRUE(next.valid);
  EXPECT_FALSE(next.redetected);
  EXPECT_NEAR(next.x_px, 83.5, 1.0);
  EXPECT_NEAR(next.y_px, 42.5, 1.0);
}

// Seed 11's suite scenario 015: an occluder hides the target from one eye while the other follows
// it; when that eye sees it again, the target has moved on further than the search radius from
// where that eye last matched it. It is searched for where the other eye's match and the last
// disparity put it, and the disparity is measured again (before, that eye stayed unmatched for a
// second, and the vergence, without a disparity, fell 11.7 deg behind the approaching target).
TEST(PatchTracker, AnEyeThatLostTheTargetLooksWhereTheOtherEyeAndTheDisparitySay) {
  const cv::Mat building = photo("building.jpg");
  const cv::Mat baboon = photo("baboon.jpg");
  const cv::Mat fruits = photo("fruits.jpg");
  Config c;
  c.acquire_at_centre = false;
  c.perspective = false;  // pasted photographs, not views
  cv::Mat left, right;
  paste_pair(building, {{&baboon, 96, {0, 0}, 20}}, left, right);
  PatchTracker t(c);
  ASSERT_TRUE(t.acquire(left, right, Seed{0.5, 0.5, -19.5, 0.5, 48}).valid);
  ASSERT_TRUE(t.track(left, right).valid);
  // Moving 12 px right a pair; hidden from the right eye (fruits pasted over it there) for four.
  for (int k = 1; k <= 6; ++k) {
    const cv::Point at(12 * k, 0);
    if (k <= 4) {
      paste_pair(
          building,
          {{&baboon, 96, at, 20}, {&fruits, 128, at - cv::Point(20, 0), 0, Pasted::right_only}},
          left, right);
    } else {
      paste_pair(building, {{&baboon, 96, at, 20}}, left, right);
    }
    const Result r = t.track(left, right);
    ASSERT_TRUE(r.valid) << k;
    if (k <= 4) continue;
    EXPECT_EQ(r.eyes, 2) << k;
    EXPECT_NEAR(r.disparity_px, 20.0, 0.5) << k;
    EXPECT_NEAR(r.x_px, 12.0 * k - 9.5, 0.5) << k;  // the mean of both eyes' reference points
  }
}

// Issue 10: a target that jumps further than the search radius is found again by the
// whole-image search, where it landed, instead of being lost (and the background fixated).
TEST(PatchTracker, FindsATargetThatJumpedAnywhereInTheImage) {
  const cv::Mat baboon = photo("baboon.jpg");
  Config c;
  c.perspective = false;  // the photograph moved, not a view of it off-axis
  c.redetect = false;
  PatchTracker without(c);
  c.redetect = true;
  PatchTracker with(c);
  ASSERT_TRUE(without.track(baboon, baboon).acquired);
  ASSERT_TRUE(with.track(baboon, baboon).acquired);
  const cv::Mat jumped = moved(baboon, 121.0, -63.0);
  EXPECT_FALSE(without.track(jumped, jumped).valid);
  const Result r = with.track(jumped, jumped);
  ASSERT_TRUE(r.valid);
  EXPECT_TRUE(r.redetected);
  EXPECT_NEAR(r.x_px, 121.0, 0.2);
  EXPECT_NEAR(r.y_px, -63.0, 0.2);
  // Then followed from there by the local search.
  const cv::Mat next = moved(baboon, 125.0, -61.0);
  const Result n = with.track(next, next);
  ASSERT_TRUE(n.valid);
  EXPECT_FALSE(n.redetected);
  EXPECT_NEAR(n.x_px, 125.0, 0.2);
}

// A far find is taken only where the verifier (the adapter's search of the pair) says an object
// is: refused, the pair is a miss and the templates stay as they were; allowed, it is taken. The
// verifier is asked with the find's point in the left image and its disparity.
TEST(PatchTracker, AFarFindIsTakenOnlyWhereTheVerifierSaysAnObjectIs) {
  const cv::Mat baboon = photo("baboon.jpg");
  Config c;
  c.perspective = false;
  PatchTracker tracker(c);
  bool allow = false;
  std::vector<cv::Point3d> asked;  // x, y, disparity
  tracker.set_verifier([&](cv::Point2d at, double disparity_px) {
    asked.emplace_back(at.x, at.y, disparity_px);
    return allow;
  });
  ASSERT_TRUE(tracker.track(baboon, baboon).acquired);
  const cv::Mat jumped = moved(baboon, 121.0, -63.0);
  const Result refused = tracker.track(jumped, jumped);
  EXPECT_FALSE(refused.valid);
  EXPECT_EQ(tracker.missed(), 1);
  ASSERT_FALSE(asked.empty());
  EXPECT_NEAR(asked.back().x, 121.0, 0.5);
  EXPECT_NEAR(asked.back().y, -63.0, 0.5);
  EXPECT_NEAR(asked.back().z, 0.0, 0.5);
  allow = true;
  const Result taken = tracker.track(jumped, jumped);
  ASSERT_TRUE(taken.valid);
  EXPECT_TRUE(taken.redetected);
  EXPECT_NEAR(taken.x_px, 121.0, 0.2);
  EXPECT_NEAR(taken.y_px, -63.0, 0.2);
  // A find near where it last matched is not asked about: followed locally from there.
  const std::size_t before = asked.size();
  const cv::Mat moved_on = moved(baboon, 125.0, -61.0);
  const Result next = tracker.track(moved_on, moved_on);
  ASSERT_TRUE(next.valid);
  EXPECT_EQ(asked.size(), before);
}

// The head's own motion moves the patch in the image: with the gaze of each pair the search starts
// where the turn has put it (a 10 deg saccade moves it 94 px, three times the search radius).
TEST(PatchTracker, PredictsThePatchFromTheHeadsOwnMotion) {
  const cv::Mat baboon = photo("baboon.jpg");
  Config c;
  c.redetect = false;  // the prediction alone
  PatchTracker t(c);
  Gaze g;
  ASSERT_TRUE(t.track(baboon, baboon, &g).acquired);
  g.left_azimuth_deg = g.right_azimuth_deg = 10.0;  // the eyes turned right: the scene moves left
  g.elevation_deg = -4.0;                           // and down: it moves up
  const double f = c.focal_length_px;
  const double dx = -f * std::tan(10.0 * CV_PI / 180.0), dy = -f * std::tan(4.0 * CV_PI / 180.0);
  const cv::Mat turned = moved(baboon, dx, dy);
  const Result r = t.track(turned, turned, &g);
  ASSERT_TRUE(r.valid);
  EXPECT_NEAR(r.x_px, dx, 0.3);
  EXPECT_NEAR(r.y_px, dy, 0.3);
  PatchTracker blind(c);
  ASSERT_TRUE(blind.track(baboon, baboon).acquired);
  EXPECT_FALSE(blind.track(turned, turned).valid);
}

// An occluder passing in front: the target is missed while hidden (not replaced by the occluder
// or the background), and found again where it reappears.
TEST(PatchTracker, KeepsItsTemplateThroughAnOcclusionAndFindsTheTargetAfter) {
  const cv::Mat baboon = photo("baboon.jpg");
  PatchTracker t(Config{});
  ASSERT_TRUE(t.track(baboon, baboon).acquired);
  for (int k = 0; k < 9; ++k) {  // 0.3 s at 30 Hz
    cv::Mat hidden = moved(baboon, 2.0 * k, 0.0);
    cv::rectangle(hidden, cv::Rect(230 + 2 * k, 170, 180, 140), cv::Scalar(90, 120, 60),
                  cv::FILLED);
    const Result r = t.track(hidden, hidden);
    EXPECT_FALSE(r.valid) << k;
    EXPECT_FALSE(r.acquired) << k;
    EXPECT_EQ(r.missed, k + 1);
  }
  const cv::Mat back = moved(baboon, 40.0, 3.0);
  const Result r = t.track(back, back);
  ASSERT_TRUE(r.valid);
  EXPECT_NEAR(r.x_px, 40.0, 0.2);
  EXPECT_NEAR(r.y_px, 3.0, 0.2);
}

// A target found by a search of the pair (components/finder) seeds the templates where it is in
// each eye, at its size; without acquire_at_centre nothing is tracked before that.
TEST(PatchTracker, TakesItsTemplatesWhereASeedSays) {
  const cv::Mat fruits = photo("fruits.jpg");
  const cv::Mat right = moved(fruits, -20.0, 0.0);  // content 20 px further left: disparity 20
  Config c;
  c.acquire_at_centre = false;
  PatchTracker t(c);
  const Result none = t.track(fruits, right);
  EXPECT_FALSE(none.valid);
  EXPECT_FALSE(none.acquired);
  const Seed seed{100.0, 50.0, 80.0, 50.0, 50};  // side rounded down to 48
  const Result a = t.acquire(fruits, right, seed);
  ASSERT_TRUE(a.valid && a.acquired);
  EXPECT_DOUBLE_EQ(a.x_px, 90.0);
  EXPECT_DOUBLE_EQ(a.y_px, 50.0);
  const Result r = t.track(moved(fruits, 3.0, -2.0), moved(right, 3.0, -2.0));
  ASSERT_TRUE(r.valid);
  EXPECT_EQ(r.eyes, 2);
  EXPECT_NEAR(r.x_px, 93.0, 0.2);
  EXPECT_NEAR(r.y_px, 48.0, 0.2);
  const Seed outside{400.0, 0.0, 380.0, 0.0, 64};
  EXPECT_FALSE(t.acquire(fruits, right, outside).valid);
  EXPECT_FALSE(t.acquired());
}

// An object in front of a background, seen with a disparity of 24 px (the background 4 px); the
// template seeded 9 px right of and 6 px above the object's centre (as a search's region may be)
// moves toward the centre within a few dozen pairs. The extent is what correlates at the
// object's disparity, not its outline: its centre lies 3 px off on the baboon (from any seed),
// 4 px on the fruits, whose smooth skins correlate short of its edges. The point slows down as it
// nears the centre, never stopping from more than a quarter pixel a pair: it first moved by whole
// pixels and stopped within 0.5 px, and the pursuit read each such step (0.1 deg) as a burst of
// velocity.
TEST(PatchTracker, MovesATemplateSeededOffTheObjectsCentreTowardItsCentre) {
  const struct {
    const char* object;
    const char* background;
    double tolerance_px;
  } scenes[] = {{"baboon.jpg", "building.jpg", 3.5}, {"fruits.jpg", "baboon.jpg", 5.0}};
  for (const auto& scene : scenes) {
    const cv::Mat background = photo(scene.background);
    const cv::Mat object = photo(scene.object)(cv::Rect(200, 150, 120, 100)).clone();
    constexpr int kDisparity = 24;
    cv::Mat left = background.clone(), right = moved(background, -4.0, 0.0);  // another depth
    const cv::Point at(280, 180);  // the object's top-left in the left eye
    object.copyTo(left(cv::Rect(at, object.size())));
    object.copyTo(right(cv::Rect(at - cv::Point(kDisparity, 0), object.size())));
    // The object's centre from the image centre ((cols - 1) / 2, (rows - 1) / 2), left eye.
    const double cx = at.x + (object.cols - 1) / 2.0 - 319.5;
    const double cy = at.y + (object.rows - 1) / 2.0 - 239.5;
    const double mean_x = cx - kDisparity / 2.0;  // the result is the mean of both eyes
    for (const int every : {5, 0}) {
      Config c;
      c.recentre_every_frames = every;
      PatchTracker t(c);
      const Seed seed{cx + 9.0, cy - 6.0, cx + 9.0 - kDisparity, cy - 6.0, 48};
      Result r = t.acquire(left, right, seed);
      ASSERT_TRUE(r.valid);
      double last_move_px = 0.0, sharpest_stop_px = 0.0;
      for (int k = 0; k < 60; ++k) {
        const Result before = r;
        r = t.track(left, right);
        ASSERT_TRUE(r.valid) << scene.object << " " << k;
        const double move_px = std::hypot(r.x_px - before.x_px, r.y_px - before.y_px);
        sharpest_stop_px = std::max(sharpest_stop_px, last_move_px - move_px);
        last_move_px = move_px;
      }
      if (every > 0) {
        EXPECT_NEAR(r.x_px, mean_x, scene.tolerance_px) << scene.object;
        EXPECT_NEAR(r.y_px, cy, scene.tolerance_px) << scene.object;
        EXPECT_LE(sharpest_stop_px, 0.3) << scene.object;
      } else {
        EXPECT_NEAR(r.x_px, mean_x + 9.0, 0.2) << scene.object;  // without: where it was seeded
        EXPECT_NEAR(r.y_px, cy - 6.0, 0.2) << scene.object;
      }
    }
  }
}

// The median of v (sorted in place).
double median(std::vector<double>& v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

TEST(PatchTracker, RecentresOnTheObjectsCentreInGeneratedScenes) {
  // Twenty generated scenes (suite seed 10, as bench/scenario_suite plays), each rendered with the
  // head fixating its target exactly, so that the target's centre is at the image centre of both
  // eyes. The template is seeded where the acquisition's search (the finder at its defaults, a
  // quarter resolution) puts the target, as after any acquisition; then the same pair is tracked
  // with re-centring, and the tracked point ends nearer the target's centre: 1.19 px as the
  // median here, against 1.90 px from the half-resolution regions alone (before the full-resolution
  // pass, object_centre) and 5.97 px for the seeds.
  const hal::sim::HeadKinematics kinematics{hal::sim::HeadGeometry{}};
  finder::Config acquisition;
  acquisition.min_disparity_px = -200;
  acquisition.max_disparity_px = 200;
  finder::Finder search(acquisition);
  std::vector<double> seeded, recentred;
  for (int index = 0; index < 20; ++index) {
    const hal::sim::Scenario scenario = hal::sim::parse_scenario(
        hal::sim::generate_scenario(10, index), "suite-10-" + std::to_string(index), "");
    const std::int64_t t_ns = 2'000'000'000;
    const hal::sim::GroundTruth truth =
        hal::sim::ground_truth(scenario, kinematics, t_ns, hal::PerJoint<double>{});
    hal::sim::ServoConfig servo;
    servo.initial_position_deg = truth.fixation.joints_deg;
    const hal::sim::SimHeadMotors motors(servo);
    hal::sim::SimCameraConfig camera;
    camera.effects.noise_sigma = 1.0;
    hal::sim::SimStereoCamera cameras(camera, kinematics, scenario, motors);
    hal::StereoFrame frame;
    frame.allocate(cameras.info());
    ASSERT_TRUE(cameras.grab(t_ns, frame));
    const finder::Result found =
        search.find(frame.left, frame.right, finder::Eyes{truth.fixation.vergence_deg, 534.0});
    // The candidate on the target: the one nearest the centre (a distractor may rank first).
    const finder::Candidate* on = nullptr;
    for (std::size_t k = 0; k < found.count; ++k) {
      const finder::Candidate& c = found.candidates[k];
      if (on == nullptr || std::hypot(c.x_px, c.y_px) < std::hypot(on->x_px, on->y_px)) on = &c;
    }
    if (on == nullptr || std::hypot(on->x_px, on->y_px) > 40.0) continue;  // not seen whole
    Config c;
    c.recentre_every_frames = 1;
    PatchTracker t(c);
    const int side =
        static_cast<int>(std::clamp(0.6 * std::min(on->width_px, on->height_px), 16.0, 128.0));
    const Result first =
        t.acquire(frame.left, frame.right,
                  Seed{on->x_px, on->y_px, on->x_px - on->disparity_px, on->right_y_px, side});
    ASSERT_TRUE(first.valid) << index;
    Result r;
    for (int k = 0; k < 40; ++k) r = t.track(frame.left, frame.right);
    ASSERT_TRUE(r.valid) << index;
    seeded.push_back(std::hypot(first.x_px, first.y_px));
    recentred.push_back(std::hypot(r.x_px, r.y_px));
  }
  ASSERT_GE(seeded.size(), 15u);
  const double seeded_px = median(seeded), recentred_px = median(recentred);
  std::cout << seeded.size() << " scenes: the seed " << seeded_px << " px off the target's centre"
            << " (median; worst " << seeded.back() << "), re-centred " << recentred_px
            << " px (worst " << recentred.back() << ")\n";
  EXPECT_LT(recentred_px, 1.5);
  EXPECT_LT(recentred_px, 0.3 * seeded_px);
}

using test::SuiteScene;

// The tracker's gaze at joints q (pan, tilt, left and right eye).
Gaze gaze_at(const hal::PerJoint<double>& q) { return {q[0] + q[2], q[0] + q[3], q[1], q[0]}; }

// Verged eyes looking off-axis see a target turned in the image, one eye more than the other:
// generated scenario 018 of seed 10 (graffiti, 1 m away) jumps 14 deg down and right at 2.38 s.
// With its template as taken (perspective off) the left eye's matches there at 0.93 and the
// right's at 0.70, 4.6 px lower; the left eye's sure match with the right's at the target's last
// depth is the target (confirm_score): found in the first pair after the jump, the right eye's
// template taken again. Without it the target was lost until the template was forgotten, 0.4 s
// later. With each whole-image peak refined by the template as the target looks there
// (perspective, the default) both eyes match well and it is found without confirm_score too.
TEST(PatchTracker, AJumpedTargetOneEyeSeesTurnedIsConfirmedByTheOther) {
  SuiteScene scene(18);
  const std::int64_t before_ns = 2'300'000'000, after_ns = 2'400'000'000;
  ASSERT_EQ(scene.truth(after_ns).target_jumps, scene.truth(before_ns).target_jumps + 1);
  const hal::PerJoint<double> q = scene.fixating(before_ns);  // the head stays there
  const Gaze gaze = gaze_at(q);
  for (const bool perspective : {false, true}) {
    for (const double confirm : {0.0, Config{}.confirm_score}) {
      SCOPED_TRACE(std::string("perspective ") + (perspective ? "on" : "off") + ", confirm_score " +
                   std::to_string(confirm));
      Config c;
      c.confirm_score = confirm;
      c.perspective = perspective;
      c.recentre_every_frames = 0;
      PatchTracker t(c);
      const hal::StereoFrame* frame = &scene.render(before_ns, q);
      ASSERT_TRUE(
          t.acquire(frame->left, frame->right, Seed{0.0, 0.0, 0.0, 0.0, 68, false}, &gaze).valid);
      frame = &scene.render(before_ns + 33'333'333, q);  // tracked once: its disparity
      ASSERT_EQ(t.track(frame->left, frame->right, &gaze).eyes, 2);
      frame = &scene.render(after_ns, q);
      const Result r = t.track(frame->left, frame->right, &gaze);
      if (!perspective && confirm == 0.0) {
        EXPECT_FALSE(r.valid) << "the scene no longer shows the case";
        continue;
      }
      ASSERT_TRUE(r.valid);
      EXPECT_TRUE(r.redetected);
      EXPECT_EQ(r.eyes, 2);
      const cv::Point2d at = scene.target_in_left(after_ns, q);
      // The tracked point is the fixation point at acquisition, the target's centre then: it
      // moved with the target (the mean of both eyes is within a few px of the left eye's view).
      EXPECT_NEAR(r.x_px, at.x, 6.0);
      EXPECT_NEAR(r.y_px, at.y, 6.0);
      // And both eyes follow it from there (the right one with its new template when confirmed).
      frame = &scene.render(after_ns + 33'333'333, q);
      const Result next = t.track(frame->left, frame->right, &gaze);
      ASSERT_TRUE(next.valid);
      EXPECT_FALSE(next.redetected);
      EXPECT_EQ(next.eyes, 2);
      EXPECT_GT(next.weaker_score, 0.9);
    }
  }
}

// Suite 018 of seed 10 again, its second jump (17 deg, at 4.53 s) with the head held where it
// fixated the target before it: 178 px left and 62 px up of the centre, the graffiti seen 18 deg
// off-axis. Refined with the template as taken, its whole-image peak scored 0.58 and 0.62 (invalid)
// and the loop coasted for 0.55 s in the wrong direction (the scenario's gaze RMS was 3.4 deg);
// refined with the template warped for where the peak is, it scores 0.90 and 0.92 in the first
// pair after the jump.
TEST(PatchTracker, AJumpedTargetSeenOffAxisIsFoundByItsViewThere) {
  SuiteScene scene(18);
  constexpr std::int64_t kJumpNs = 4'534'900'000;
  PatchTracker t{Config{}};
  hal::PerJoint<double> held{};
  int k = 0;
  for (std::int64_t t_ns = 2'900'000'000; t_ns < kJumpNs; t_ns += 33'333'333, ++k) {
    held = scene.fixating(t_ns);
    const hal::StereoFrame& frame = scene.render(t_ns, held);
    const Gaze g = gaze_at(held);
    const Result r = k == 0 ? t.acquire(frame.left, frame.right, Seed{0, 0, 0, 0, 64, false}, &g)
                            : t.track(frame.left, frame.right, &g);
    ASSERT_TRUE(r.valid) << t_ns * 1e-9;
  }
  const std::int64_t after_ns = kJumpNs + 30'000'000;
  ASSERT_EQ(scene.truth(after_ns).target_jumps, scene.truth(kJumpNs - 40'000'000).target_jumps + 1);
  const hal::StereoFrame& frame = scene.render(after_ns, held);
  const Gaze g = gaze_at(held);
  const Result r = t.track(frame.left, frame.right, &g);
  const cv::Point2d left = scene.target_in(true, after_ns, held);
  const cv::Point2d right = scene.target_in(false, after_ns, held);
  ASSERT_GT(std::hypot(left.x, left.y), 150.0) << "the scene no longer shows the case";
  ASSERT_TRUE(r.valid);
  EXPECT_TRUE(r.redetected);
  EXPECT_EQ(r.eyes, 2);
  EXPECT_GT(r.weaker_score, 0.85);
  EXPECT_NEAR(r.x_px, 0.5 * (left.x + right.x), 4.0);
  EXPECT_NEAR(r.y_px, left.y, 4.0);
}

// A search finds the target where the eyes do not look yet, and the template is taken there; the
// saccade then centres it. Seen off-axis by a verged eye on a tilted head the target is stretched
// and turned against its centred view: the first ten generated scenes of seed 10 whose target the
// finder finds with the head turned 15 and 20 deg of pan (and a third of that in tilt) away from
// fixating it at 5.2 s; the template seeded where the finder puts it, then the same instant seen
// with the head fixating the target.
TEST(PatchTracker, ATemplateTakenOffAxisMatchesTheTargetOnceCentred) {
  finder::Config acquisition;
  acquisition.max_disparity_px = 224;
  finder::Finder search(acquisition);
  std::vector<double> plain, warped;  // the weaker eye's score once centred (0: lost)
  for (int index = 0; index < 40 && warped.size() < 10; ++index) {
    SuiteScene scene(index);
    const std::int64_t t_ns = 5'200'000'000;
    const hal::PerJoint<double> fixating = scene.fixating(t_ns);
    for (const double off_deg : {15.0, 20.0}) {
      hal::PerJoint<double> away = fixating;
      away[0] += off_deg;
      away[1] -= off_deg / 3.0;
      const Gaze before = gaze_at(away);
      const hal::StereoFrame& frame = scene.render(t_ns, away);
      const finder::Result f =
          search.find(frame.left, frame.right, finder::Eyes{away[2] - away[3], 534.0});
      // Its best candidate the target, off-axis (a distractor may rank first).
      if (!f.found || std::hypot(f.best.x_px, f.best.y_px) < 150.0) continue;
      const finder::Candidate& on = f.best;
      const int side =
          static_cast<int>(std::clamp(0.6 * std::min(on.width_px, on.height_px), 16.0, 128.0));
      const Seed seed{on.x_px, on.y_px, on.x_px - on.disparity_px, on.right_y_px, side};
      PatchTracker trackers[2] = {PatchTracker(Config{}), PatchTracker(Config{})};
      Config c;
      c.perspective = false;
      trackers[0] = PatchTracker(c);
      const cv::Mat left = frame.left.clone(), right = frame.right.clone();
      for (PatchTracker& t : trackers) ASSERT_TRUE(t.acquire(left, right, seed, &before).valid);
      const Gaze after = gaze_at(fixating);
      const hal::StereoFrame& centred = scene.render(t_ns, fixating);
      for (int k = 0; k < 2; ++k) {
        const Result r = trackers[k].track(centred.left, centred.right, &after);
        (k == 0 ? plain : warped).push_back(r.eyes == 2 ? r.weaker_score : 0.0);
        std::cout << "scene " << index << ", " << off_deg << " deg off, "
                  << (k == 0 ? "as taken" : "warped") << ": eyes " << r.eyes << ", weaker "
                  << r.weaker_score << ", at (" << r.x_px << ", " << r.y_px << ")\n";
        // Where it is: the seed's point on the target, near the centre the head fixates (the
        // finder's box centre is off the target's by up to about 30 px this far off-axis).
        if (k == 1 && r.valid) {
          EXPECT_LT(std::hypot(r.x_px, r.y_px), 35.0) << index;
        }
      }
    }
  }
  ASSERT_GE(warped.size(), 10u);
  auto lost = [](const std::vector<double>& v) { return std::count(v.begin(), v.end(), 0.0); };
  const auto lost_plain = lost(plain), lost_warped = lost(warped);
  std::cout << warped.size() << " views: in both eyes once centred, as taken "
            << plain.size() - lost_plain << ", warped " << warped.size() - lost_warped
            << "; the weaker eye's score warped, median " << median(warped) << "\n";
  // Measured: 5 of 11 as taken, 10 of 11 warped (the one left: scene 1 at 20 deg, one eye's view
  // cut by the image edge), median 0.90.
  EXPECT_LE(lost_warped, 1);
  EXPECT_GE(lost_plain, 4);
  EXPECT_GT(median(warped), 0.85);
}

// A target coming nearer fast: generated scenario 016 of seed 10, 2.0 m to 0.88 m in 1.5 s (its
// image 2.3 times larger), seen by a head that fixates it exactly in every pair. Trying 4 px
// larger or smaller only when the score falls behind lost it at 0.9 m; the size that follows the
// target's vergence (the eyes' plus its disparity) keeps it, and past the largest template the
// patch is taken again as the target now looks.
TEST(PatchTracker, ATargetComingNearerFastIsFollowedByItsDistance) {
  SuiteScene scene(16);
  for (const bool follow : {false, true}) {
    Config c;
    c.scale_with_depth = follow;
    PatchTracker t(c);
    int lost = 0;
    double worst_px = 0.0;
    Result r;
    for (int k = 0; k < 60; ++k) {  // 4.0 s to 6.0 s; the ramp is 4.31-5.83 s
      const std::int64_t t_ns = 4'000'000'000 + k * 33'333'333LL;
      const hal::PerJoint<double> q = scene.fixating(t_ns);
      const hal::StereoFrame& frame = scene.render(t_ns, q);
      const Gaze g = gaze_at(q);
      r = k == 0 ? t.acquire(frame.left, frame.right, Seed{0, 0, 0, 0, 64, false}, &g)
                 : t.track(frame.left, frame.right, &g);
      if (r.eyes < 2) {
        ++lost;
      } else {
        worst_px = std::max(worst_px, std::hypot(r.x_px, r.y_px));  // the target's centre is at 0
      }
    }
    std::cout << (follow ? "following the distance" : "4 px steps when the score falls")
              << ": pairs not matched in both eyes " << lost << " of 60, the tracked point at most "
              << worst_px << " px off\n";
    if (follow) {
      EXPECT_EQ(lost, 0);
      EXPECT_LT(worst_px,
                8.0);  // the patches taken again past 128 px drift a little (measured 6.2)
    } else {
      EXPECT_GT(lost, 0) << "the scene no longer shows the case";
    }
  }
}

// A near target receding fast moves apart in the two eyes by the change of its disparity, which
// the eyes' turn does not predict: generated scenario 029 of seed 10, fruits 0.53 m away ramping
// to 2.8 m at 1.2 m/s from 0.67 s, the head fixating it exactly. In the ramp's first pair both
// eyes matched at 0.95, 16 px apart from their predictions along x, and the left eye's match was
// dropped as "something else" (more than 12 px) then and in every pair after it, so the loop ran
// on one eye and lost the target (2 losses in the suite). Measured now: both eyes in all 33 pairs,
// the tracked point at most 1.3 px off.
TEST(PatchTracker, ANearTargetRecedingFastStaysMatchedInBothEyes) {
  SuiteScene scene(29);
  PatchTracker t{Config{}};
  int single = 0;
  double worst_px = 0.0;
  for (int k = 0; k < 34; ++k) {  // 0.5 s to 1.6 s
    const std::int64_t t_ns = 500'000'000 + k * 33'333'333LL;
    const hal::PerJoint<double> q = scene.fixating(t_ns);
    const hal::StereoFrame& frame = scene.render(t_ns, q);
    const Gaze g = gaze_at(q);
    const Result r = k == 0 ? t.acquire(frame.left, frame.right, Seed{0, 0, 0, 0, 64, false}, &g)
                            : t.track(frame.left, frame.right, &g);
    ASSERT_TRUE(r.valid) << k;
    if (k == 0) continue;
    single += r.eyes < 2;
    worst_px = std::max(worst_px, std::hypot(r.x_px, r.y_px));  // the target's centre is at 0
  }
  const double receded_m = scene.truth(1'600'000'000).target.range_m;
  std::cout << "receding to " << receded_m << " m: pairs matched in one eye only " << single
            << " of 33, the tracked point at most " << worst_px << " px off\n";
  ASSERT_GT(receded_m, 1.5) << "the scene no longer shows the case";
  EXPECT_EQ(single, 0);
  EXPECT_LT(worst_px, 3.0);
}

// A suite scene played from `start_ns` to `end_ns` with the head fixating its target until
// `step_ns` (a depth step, a jump) and held still from then on; the template is taken at the first
// pair, `seed_px` square, at the image centre. With `search`, a pair that misses the target is
// searched and the target looked for at each candidate, as patch_tracker's component does.
struct StepRun {
  std::int64_t step_ns = 0, end_ns = 0;
  int seed_px = 64;
  std::int64_t start_ns = 500'000'000;
  finder::Finder* search = nullptr;
};
// Of the pairs from the third after the step: how many, and how many found the target in both
// eyes within 2 px of its centre and of its disparity (`report` says how each other one did); and
// how many pairs after the step track() missed.
struct AfterStep {
  int pairs = 0, on_target = 0, missed = 0;
  std::string report;
};
AfterStep track_through_step(SuiteScene& scene, const StepRun& run) {
  PatchTracker t{Config{}};
  hal::PerJoint<double> held{};
  AfterStep a;
  int after = 0;
  for (int k = 0;; ++k) {
    const std::int64_t t_ns = run.start_ns + k * 33'333'333LL;
    if (t_ns > run.end_ns) break;
    hal::PerJoint<double> q = scene.fixating(t_ns);
    if (t_ns < run.step_ns) {
      held = q;
    } else {
      q = held;
    }
    const hal::StereoFrame& frame = scene.render(t_ns, q);
    const Gaze g = gaze_at(q);
    Result r = k == 0 ? t.acquire(frame.left, frame.right, Seed{0, 0, 0, 0, run.seed_px, false}, &g)
                      : t.track(frame.left, frame.right, &g);
    if (t_ns >= run.step_ns) a.missed += r.missed > 0;
    if (run.search != nullptr && !r.valid && t.missed() > 0) {
      const finder::Result f = run.search->find(
          frame.left, frame.right, finder::Eyes{g.left_azimuth_deg - g.right_azimuth_deg, 534.0});
      for (std::size_t c = 0; c < f.count && !r.valid; ++c) {
        r = t.reacquire(frame.left, frame.right, reacquire_seed(f.candidates[c]), &g);
      }
    }
    if (t_ns < run.step_ns) continue;
    if (++after < 3) continue;
    const cv::Point2d left = scene.target_in(true, t_ns, q),
                      right = scene.target_in(false, t_ns, q);
    const bool on = r.valid && r.eyes == 2 && std::abs(r.x_px - 0.5 * (left.x + right.x)) < 2.0 &&
                    std::abs(r.y_px - left.y) < 2.0 &&
                    std::abs(r.disparity_px - (left.x - right.x)) < 2.0;
    ++a.pairs;
    a.on_target += on;
    if (!on) {
      std::ostringstream s;
      s << t_ns * 1e-9 << " s: valid " << r.valid << ", eyes " << r.eyes << ", at " << r.x_px
        << ", " << r.y_px << " px, disparity " << r.disparity_px << "; the target at "
        << 0.5 * (left.x + right.x) << ", " << left.y << " px, disparity " << left.x - right.x
        << "\n";
      a.report += s.str();
    }
  }
  return a;
}

// Suite 029 of seed 10 again: the target has receded to 2.8 m, where the template, taken at
// 0.53 m, is at its smallest (16 px, for a target now 12 px across), and steps to 1.45 m at
// 4.2931 s, its image twice as large and 34 px away (the eyes sit ahead of the pan axis). The
// head holds still from the step on. The small template matched a patch of the background near
// where the target had been (0.96 in one eye, 0.83 in the other) and followed it from then on;
// a match at another depth than the target's now makes the next pair search the whole image at
// every size, and the target, at its new size, matches better.
TEST(PatchTracker, ATargetSteppingNearerIsFoundAtItsNewSizeNotALookAlikeAtTheOldOne) {
  SuiteScene scene(29);
  const AfterStep a = track_through_step(scene, {4'293'100'000, 4'800'000'000, 64});
  ASSERT_GT(scene.truth(4'200'000'000).target.range_m, 2.7) << "the scene no longer shows the case";
  ASSERT_LT(scene.truth(4'400'000'000).target.range_m, 1.5) << "the scene no longer shows the case";
  EXPECT_GT(a.pairs, 0);
  EXPECT_EQ(a.on_target, a.pairs) << a.report;
}

// Generated scenario 019 of seed 13: the target (messi5, 0.25 m) steps from 0.73 m to 2.84 m at
// 1.2769 s, its image a 3.9th as large and, with the head held, 9 deg away (the eyes sit above and
// ahead of the pan and tilt axes); a distractor at 1.27 m is now nearer than it. The whole-image
// search tried the template down to 1/2.8 of its size, 39 % too large to be found, and the target
// was lost; the search for a new one then took the distractor (gaze RMS 23.7 deg, in the fovea
// 17 % of the run). At 1/4 it is found in the pairs after the step. The template is 108 px, as a
// seed of 0.6 of the target's height (183 px at 0.73 m) is: at a quarter, 28 px (a quarter of a
// 64 px one is under the 24 px a far step keeps).
TEST(PatchTracker, ATargetSteppingToAQuarterOfItsSizeIsFoundAtThatSize) {
  SuiteScene scene(19, 13);
  // Until just before the jump, at 1.6016 s.
  const AfterStep a = track_through_step(scene, {1'276'900'000, 1'580'000'000, 108});
  ASSERT_LT(scene.truth(1'200'000'000).target.range_m, 0.8) << "the scene no longer shows the case";
  ASSERT_GT(scene.truth(1'300'000'000).target.range_m, 2.7) << "the scene no longer shows the case";
  ASSERT_GE(a.pairs, 6);
  EXPECT_EQ(a.on_target, a.pairs) << a.report;
}

// Generated scenario 002 of seed 13: the target (starry_night, 0.28 x 0.23 m) is acquired at
// 0.95 m with an 88 px template (a seed of 0.6 of its height, as the suite run took), steps to
// 2.65 m at 1.6264 s and from there to 0.56 m at 3.2196 s, 4.7 times larger: the template, 32 px
// at 2.65 m, then stands for 160 px of it, past the largest its base gives (128), so no size of the
// whole-image search finds it. In the suite the target was fixated again only once lost, 12 pairs
// later, as the acquisition policy's new target (gaze RMS 2.35 deg, vergence 4.34 deg). The
// search's candidate, the target at its new disparity, is matched at a quarter resolution (a
// 40 px template) in the first pair after the step, and the templates taken again at full
// resolution there.
TEST(PatchTracker, ATargetSteppingNearerThanItsTemplateCanGrowIsFoundAtASearchsCandidate) {
  SuiteScene scene(2, 13);
  finder::Config fc;
  fc.max_disparity_px = 224;  // patch_tracker's component's default
  finder::Finder search(fc);
  StepRun run{3'219'600'000, 3'550'000'000, 88};
  run.start_ns = 1'200'000'000;  // the target at 0.95 m until 1.6264 s
  const AfterStep alone = track_through_step(scene, run);
  ASSERT_GT(scene.truth(3'200'000'000).target.range_m, 2.6) << "the scene no longer shows the case";
  ASSERT_LT(scene.truth(3'250'000'000).target.range_m, 0.6) << "the scene no longer shows the case";
  EXPECT_EQ(alone.on_target, 0) << "the tracker alone finds it: the test no longer shows the case";
  run.search = &search;
  const AfterStep a = track_through_step(scene, run);
  EXPECT_EQ(a.missed, 1) << "only the first pair after the step";
  ASSERT_GE(a.pairs, 7);
  EXPECT_EQ(a.on_target, a.pairs) << a.report;
}

// Generated scenario 019 of seed 14: the target (butterfly, 0.32 x 0.36 m at 1.5 m) jumps 19.8 deg
// up at 6.2619 s, to 201 px above the image centre, and its top is cut by the image's edge: its
// 92 px template cannot be placed inside the image where it is, and neither the local nor the
// whole-image search finds it. It was fixated again only once lost, 12 pairs later (re-fixation
// 0.77 s; gaze RMS 1.36 deg). The search's candidate is matched with the part of the template
// inside the image, from the first pair after the jump, the head held still.
TEST(PatchTracker, ATargetCutByTheImagesEdgeIsFoundAtASearchsCandidate) {
  SuiteScene scene(19, 14);
  finder::Config fc;
  fc.max_disparity_px = 224;  // patch_tracker's component's default
  finder::Finder search(fc);
  StepRun run{6'261'900'000, 6'600'000'000, 92};
  run.start_ns = 5'500'000'000;
  const AfterStep alone = track_through_step(scene, run);
  const hal::PerJoint<double> before = scene.fixating(6'250'000'000);
  ASSERT_LT(scene.target_in(true, 6'300'000'000, before).y, -190.0)
      << "the scene no longer shows the case";
  EXPECT_EQ(alone.on_target, 0) << "the tracker alone finds it: the test no longer shows the case";
  run.search = &search;
  const AfterStep a = track_through_step(scene, run);
  ASSERT_GE(a.pairs, 7);
  EXPECT_EQ(a.on_target, a.pairs) << a.report;
}

TEST(PatchTracker, RejectsBadImagesAndParameters) {
  PatchTracker t(Config{});
  const cv::Mat small(40, 40, CV_8UC3, cv::Scalar::all(0));
  EXPECT_FALSE(t.track(small, small).valid);
  const cv::Mat a(480, 640, CV_8UC3, cv::Scalar::all(0)), b(480, 640, CV_8UC1, cv::Scalar::all(0));
  EXPECT_FALSE(t.track(a, b).valid);
  const cv::Mat f(480, 640, CV_32FC1, cv::Scalar::all(0));
  EXPECT_FALSE(t.track(f, f).valid);
  const auto message = [](Config c) {
    try {
      PatchTracker bad(c);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  Config c;
  c.patch_px = 66;
  EXPECT_NE(message(c).find("'patch_px' = 66 must be a multiple of 4"), std::string::npos)
      << message(c);
  c = Config{};
  c.patch_px = 132;  // its dot products would overflow 32 bits
  EXPECT_NE(message(c).find("'patch_px' = 132 is out of range [16, 128]"), std::string::npos);
  c = Config{};
  c.search_px = 0;
  EXPECT_NE(message(c).find("'search_px' = 0 is out of range [4, 256]"), std::string::npos);
  c = Config{};
  c.min_score = 2;
  EXPECT_NE(message(c).find("'min_score'"), std::string::npos);
  c = Config{};
  c.focal_length_px = 0;
  EXPECT_NE(message(c).find("'focal_length_px' = 0 is out of range [1, 100000]"),
            std::string::npos);
  c = Config{};
  c.rescale_below = -0.5;
  EXPECT_NE(message(c).find("'rescale_below' = -0.5 is out of range [0, 1]"), std::string::npos);
  c = Config{};
  c.confirm_score = 1.5;
  EXPECT_NE(message(c).find("'confirm_score' = 1.5 is out of range [0, 1]"), std::string::npos);
  c = Config{};
  c.forget_frames = -1;
  EXPECT_NE(message(c).find("'forget_frames' = -1 is out of range [0, 1000]"), std::string::npos);
}

}  // namespace
}  // namespace fovea::patch_tracker
