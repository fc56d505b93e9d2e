// Issue 10: fixation with a real camera's timing (the simulated camera's defaults: 40 ms from
// exposure to delivery, 5 ms jitter, 1 % of frames lost), in lockstep with fixed seeds: saccades to
// a target that jumps, acquisition from a head that does not start on the target, generated scenes
// with distractors and an occluder. Bounds sit at the level achieved (figures in the comments); the
// whole randomised suite is a benchmark (bench/scenario_suite), not a test.
#include <gtest/gtest.h>

#include <filesystem>
#include <map>
#include <string>

#include "graph_runs.hpp"
#include "hal/sim/scenario_suite.hpp"
#include "test_util.hpp"

namespace fovea {
namespace {

using test::run_to_end;

nlohmann::json run_tracking(const std::map<std::string, std::string>& extra, int domain) {
  std::map<std::string, std::string> args{{"clock", "lockstep"}};
  args.insert(extra.begin(), extra.end());
  test::TempDir out;
  auto r = run_to_end(std::string(FOVEA_SOURCE_DIR) + "/config/sim_tracking.xml", args, domain,
                      out.path());
  const auto& m = r["metrics"];
  std::cout << "acquire " << m["acquire_s"] << " s, jumps " << m["jumps"] << " (re-fixation median "
            << m["refixation_s_median"] << " s, max " << m["refixation_s_max"] << ", failed "
            << m["refixations_failed"] << "), gaze rms " << m["gaze_error_deg_rms_tracking"]
            << " deg, in fovea " << m["target_in_fovea_fraction_tracking"] << ", vergence rms "
            << m["vergence_error_deg_rms_tracking"] << " deg, losses " << m["losses"] << "\n";
  EXPECT_EQ(m["lockstep_timeouts"].get<double>(), 0);
  return r;
}

// Scenario `index` of the generated suite of `seed` (fovea experiment scenario-suite --seed SEED,
// its file INDEX.xml), from a head that does not start on the target; `extra` the graph's other
// arguments.
nlohmann::json run_generated(std::uint64_t seed, int index, int domain,
                             std::map<std::string, std::string> extra = {}) {
  test::TempDir dir;
  extra["scenario"] = dir.write("scenario.xml", hal::sim::generate_scenario(seed, index));
  extra["start_fixated"] = "false";
  return run_tracking(extra, domain);
}

// hal/sim/scenarios/jumps.xml, the head on the target at the start: jumps of 9, 14.5 and 18 deg
// are each followed by one saccade and re-fixated (before issue 10 the first was lost for good: the
// search covered ±32 px and the background was taken instead). The last jump, 20 deg down to the
// left, is not found again by the whole-image search (the target, seen obliquely, matches its
// template below 0.75): the template is forgotten after 12 pairs and the target found again by a
// search of the pair. Measured: all 4 re-fixated, median 0.22 s, max 0.60 s (that last one); in
// the fovea 0.992 of the tracking time; vergence rms 0.041 deg. (With 30 pairs before forgetting
// it, that jump was not re-fixated before the end: 1 of 4 failed, in the fovea 0.88. Before the
// search was rectified for the eyes' vergence and the tracker corrected for parallax: max 0.57 s,
// in the fovea 0.996; rectified alone 0.70 s and 0.983. The rectified search finds the target in
// one search here too, and acquires suite scenario 030, which the search of the eyes' own pair
// never did.)
TEST(Fixation, JumpsAreFollowedBySaccadesAndRefixated) {
  const auto r = run_tracking(
      {{"scenario", std::string(FOVEA_SOURCE_DIR) + "/hal/sim/scenarios/jumps.xml"}}, 190);
  const auto& m = r["metrics"];
  EXPECT_EQ(m["jumps"].get<double>(), 4);
  EXPECT_GE(m["tracker_saccades"].get<double>(), 4);
  EXPECT_EQ(m["refixations_failed"].get<double>(), 0);
  EXPECT_LE(m["refixation_s_median"].get<double>(), 0.25);
  EXPECT_LE(m["refixation_s_max"].get<double>(), 0.75);
  EXPECT_GE(m["target_in_fovea_fraction_tracking"].get<double>(), 0.95);
  EXPECT_LE(m["vergence_error_deg_rms_tracking"].get<double>(), 0.1);
  EXPECT_LE(m["losses"].get<double>(), 1);
}

// The sinusoid of issue 5 through a camera 40 ms late: the tracker acts at each image's delivery
// with the joints of that time (Header.delivered_ns), so a lockstep run repeats exactly. Measured:
// rms 0.293 deg (0.306 before session 7), max 2.98 (the start: the target already moves at 31
// deg/s), 0.192 after acquisition; ideal camera 0.155 / 1.58 (closed_loop_test).
TEST(Fixation, PursuitThroughACameraFortyMillisecondsLateRepeatsExactly) {
  const auto a = run_tracking({}, 191);
  const auto b = run_tracking({}, 192);
  const auto& m = a["metrics"];
  EXPECT_LE(m["gaze_error_deg_rms"].get<double>(), 0.32);
  EXPECT_LE(m["gaze_error_deg_max"].get<double>(), 3.2);
  EXPECT_GE(m["target_in_fovea_fraction_tracking"].get<double>(), 0.99);
  EXPECT_GT(m["sim_frames_dropped"].get<double>(), 0);
  EXPECT_EQ(m["gaze_error_deg_rms"], b["metrics"]["gaze_error_deg_rms"]);
  EXPECT_EQ(m["gaze_error_deg_max"], b["metrics"]["gaze_error_deg_max"]);
  EXPECT_EQ(m["vergence_error_deg_rms"], b["metrics"]["vergence_error_deg_rms"]);
}

// Generated scenes (fovea experiment scenario-suite --seed 10) from a head that starts looking
// elsewhere: the patch tracker's templates come from a search of the pair for the nearest large
// textured object (components/finder), and the head saccades there.
TEST(Fixation, GeneratedScenesAreAcquiredFromANonFixatedStart) {
  // 011: two jumps (11.2, 14.1 deg), pursuit 22 deg/s, target at 2.5 m, two distractors (one
  // moving), start 12.2 deg off. Measured (session 7, the seed re-centred on the object, vergence
  // on the patch's disparity): acquired at 0.17 s; re-fixations 0.20 / 0.23 s; rms 0.36 deg
  // (session 20, re-centred in space; 0.41 before, 0.74 before re-centring); in the fovea 1.0; no
  // loss. Vergence rms 0.008 deg (session 17: 0.076 deg while the vergence's approach just after
  // the acquisition was counted; the evaluator's README).
  {
    const auto r = run_generated(10, 11, 193);
    const auto& m = r["metrics"];
    EXPECT_GE(m["acquire_s"].get<double>(), 0);
    EXPECT_LE(m["acquire_s"].get<double>(), 0.3);
    EXPECT_EQ(m["refixations_failed"].get<double>(), 0);
    EXPECT_LE(m["refixation_s_max"].get<double>(), 0.35);
    EXPECT_LE(m["gaze_error_deg_rms_tracking"].get<double>(), 0.5);
    EXPECT_GE(m["target_in_fovea_fraction_tracking"].get<double>(), 0.99);
    EXPECT_LE(m["vergence_error_deg_rms_tracking"].get<double>(), 0.03);
    EXPECT_EQ(m["losses"].get<double>(), 0);
  }
  // 023: no jumps, pursuit 8 deg/s, a random walk, two distractors, an occluder in front of the
  // target for 0.24 s, start 10.6 deg off: the occluder does not take the fixation. Measured:
  // acquired at 0.17 s; rms 0.17 deg; in the fovea 1.0 (7 frames occluded); no loss. (Until
  // session 21 the suite's occluder stood in view from the start, and this scene started 9.7 deg
  // off: rms 0.16 deg in session 20, 0.18 in sessions 16-19, 0.29 before re-centring.)
  {
    const auto r = run_generated(10, 23, 194);
    const auto& m = r["metrics"];
    EXPECT_GT(m["occluded_frames"].get<double>(), 0);
    EXPECT_GE(m["acquire_s"].get<double>(), 0);
    EXPECT_LE(m["acquire_s"].get<double>(), 0.3);
    EXPECT_LE(m["gaze_error_deg_rms_tracking"].get<double>(), 0.25);
    EXPECT_GE(m["target_in_fovea_fraction_tracking"].get<double>(), 0.99);
    EXPECT_EQ(m["losses"].get<double>(), 0);
  }
  // 010: the target steps from 1.8 m to 0.84 m (2.1 times larger: past the largest template the
  // patch taken at 1.8 m gives), with pursuit, a random walk, distractors and an occluder. A search
  // of each pair from the first the target is missed in finds it at its candidate, matched at a
  // reduced resolution (patch_tracker README: loss). Measured: rms 0.56 deg, in the fovea 1.0,
  // vergence rms 0.06 deg, no loss (before, found only once lost, 12 pairs later, and by the
  // acquisition's policy: rms 0.84 deg, in the fovea 0.98, vergence rms 1.13 deg). Session 18's
  // re-centring, by whole pixels, gave 0.36 deg: moving a quarter of the way a pair, the tracked
  // point is still 0.15 deg further from the object's centre when the step takes the template
  // again (not re-centred after), and it stays 0.43 deg off in azimuth, against 0.10 (over five
  // generated suites the change lowered 66 scenarios' rms and raised 21's: bench/README.md,
  // session 19). Session 20 re-centres in space (finder::ViewGeometry): the card at 0.84 m is
  // larger on its nearer, upper side, and the centre of its box in the image lies above its own:
  // 0.36 deg.
  {
    const auto r = run_generated(10, 10, 187);
    const auto& m = r["metrics"];
    EXPECT_GE(m["acquire_s"].get<double>(), 0);
    EXPECT_LE(m["acquire_s"].get<double>(), 0.3);
    EXPECT_LE(m["gaze_error_deg_rms_tracking"].get<double>(), 0.45);
    EXPECT_GE(m["target_in_fovea_fraction_tracking"].get<double>(), 0.99);
    EXPECT_LE(m["vergence_error_deg_rms_tracking"].get<double>(), 0.2);
    EXPECT_EQ(m["losses"].get<double>(), 0);
  }
  // 017: a 0.22 m card at 2.4 m (home.jpg) whose upper half is blank sky: about 1250 px² of it is
  // textured, under the core's area limit of 1500 px², until it comes nearer. The patch tracker's
  // search keeps regions from 1000 px² (its finder_min_size_m leaves out the small near cards
  // the larger limit was for). Measured: acquired at 0.17 s (1.97 s with 1500 px²); rms 0.31
  // deg; in the fovea 1.0; the occluder (6 frames) does not take the fixation; no loss.
  {
    const auto r = run_generated(10, 17, 214);
    const auto& m = r["metrics"];
    EXPECT_GT(m["occluded_frames"].get<double>(), 0);
    EXPECT_GE(m["acquire_s"].get<double>(), 0);
    EXPECT_LE(m["acquire_s"].get<double>(), 0.3);
    EXPECT_LE(m["gaze_error_deg_rms_tracking"].get<double>(), 0.45);
    EXPECT_GE(m["target_in_fovea_fraction_tracking"].get<double>(), 0.99);
    EXPECT_EQ(m["losses"].get<double>(), 0);
  }
  // 030: a 0.21 m card at 2.2 m, the eyes verged on 0.8 m before a wall at 5.1 m, 15 deg off. At
  // the left image's edge a 20 x 72 px piece of the wall (1072 px²), its blocks half beyond the
  // view, matches just nearer than the card: with the area limit at 1000 px² alone the head took
  // it first and acquired the card at 4.53 s. A region narrower than a block at an edge of either
  // eye's image is no candidate (finder README: slivers). Measured: acquired at 0.47 s; the jump
  // re-fixated in 0.20 s; rms 0.13 deg; in the fovea 1.0; no loss.
  {
    const auto r = run_generated(10, 30, 215);
    const auto& m = r["metrics"];
    EXPECT_GE(m["acquire_s"].get<double>(), 0);
    EXPECT_LE(m["acquire_s"].get<double>(), 0.7);
    EXPECT_EQ(m["refixations_failed"].get<double>(), 0);
    EXPECT_LE(m["gaze_error_deg_rms_tracking"].get<double>(), 0.3);
    EXPECT_GE(m["target_in_fovea_fraction_tracking"].get<double>(), 0.99);
    EXPECT_EQ(m["losses"].get<double>(), 0);
  }
  // 031: the target at 0.6 m steps back to 1.3 m (its image halves, its disparity moves 96 px),
  // then jumps 8.5 and 6.8 deg, with a depth ramp to 2.1 m and an occluder. The whole-image search
  // judges a find at the smaller size by the disparity that size says (before, both jumps were
  // never re-fixated: rms 30.7 deg, 2 losses). Measured: re-fixations 0.30 / 0.33 s; no loss; in
  // the fovea 1.0; rms 0.27 deg (0.29 with session 20's suite, whose occluder stood in view from
  // the start; 0.89 until session 20 re-centred in space: at 0.6 m the gaze sat above the card's
  // centre); vergence rms 0.067 deg (0.19 with the approach after the acquisition counted). (When
  // the bounds were first set: in the fovea 0.84, rms 2.15 deg.)
  {
    const auto r = run_generated(10, 31, 188);
    const auto& m = r["metrics"];
    EXPECT_EQ(m["jumps"].get<double>(), 2);
    EXPECT_EQ(m["refixations_failed"].get<double>(), 0);
    EXPECT_LE(m["refixation_s_max"].get<double>(), 0.5);
    EXPECT_EQ(m["losses"].get<double>(), 0);
    EXPECT_GE(m["target_in_fovea_fraction_tracking"].get<double>(), 0.95);
    EXPECT_LE(m["gaze_error_deg_rms_tracking"].get<double>(), 0.5);
    EXPECT_LE(m["vergence_error_deg_rms_tracking"].get<double>(), 0.1);
  }
}

// Seed 17's 022 (fovea experiment scenario-suite --seed 17): pursuit at 31 deg/s, a jump of 10.6
// deg, three moving distractors, and at 4.07 s a step in depth from 2.9 m to 2.2 m. The pair after
// the step is searched whole at the sizes a step gives; the target, where it was, matched at 0.87
// at its old size, and the building behind, 200 px away, at 0.88 with the template at half its
// size. Until session 21 the better score was taken, the head saccaded to the building and
// fixated it to the end (rms 14.1 deg, in the fovea 0.55, a loss); a find away from where the
// target stepped must now match better by 0.05 (patch_tracker README: depth steps). Measured: rms
// 0.50 deg, in the fovea 0.99, no loss.
TEST(Fixation, AStepInDepthIsNotTakenForABackgroundLookAlikeElsewhere) {
  const auto r = run_generated(17, 22, 185);
  const auto& m = r["metrics"];
  EXPECT_GE(m["patch_redetections"].get<double>(), 1);  // the step was searched for
  EXPECT_EQ(m["losses"].get<double>(), 0);
  EXPECT_LE(m["gaze_error_deg_rms_tracking"].get<double>(), 0.7);
  EXPECT_GE(m["target_in_fovea_fraction_tracking"].get<double>(), 0.97);
}

// Seed 18's 013: a 0.35 m card coming from 2.4 m to 0.77 m, three jumps, two moving distractors
// before a wall at 7.6 m. At 3.87 s it jumps 18 deg to 27 deg off the head, still in view. The
// eyes, verged at 15.8 deg, see it there on rows 11 px apart; the search's candidate was matched
// at 0.96 in both eyes and turned down for that, as not on one row, and 0.17 s later the
// whole-image search took a look-alike in the wall, at a quarter of the template's size, for the
// target stepped four times farther (its disparity, -141 px, inside the window the step's
// prediction then allowed, -110 +- 33 px): the wall was fixated to the end (rms 30.7 deg, in the
// fovea 0.47, two losses). Now the rows are compared with the candidate's own (patch_tracker
// README: loss), and at a quarter size the window is +- 16 px. Measured: every jump re-fixated
// (0.20 s median, 0.27 s max), rms 0.53 deg, in the fovea 1.0, no loss.
TEST(Fixation, AJumpToWhereVergedEyesSeeTheTargetOnDifferentRowsIsFollowed) {
  const auto r = run_generated(18, 13, 217);
  const auto& m = r["metrics"];
  EXPECT_EQ(m["jumps"].get<double>(), 3);
  EXPECT_EQ(m["refixations_failed"].get<double>(), 0);
  EXPECT_LE(m["refixation_s_max"].get<double>(), 0.4);
  EXPECT_EQ(m["losses"].get<double>(), 0);
  EXPECT_LE(m["gaze_error_deg_rms_tracking"].get<double>(), 0.75);
  EXPECT_GE(m["target_in_fovea_fraction_tracking"].get<double>(), 0.97);
}

// Seed 19's 010: a baboon card moving at 23 deg/s steps from 2.5 m to 0.76 m at 1.28 s, 3.3 times
// larger, more than its template can grow. The whole-image search found a patch of the wall at
// 7.8 m at the template's size (0.79, 43 px farther, inside max_disparity_change_px) and the head
// fixated the wall to the end (rms 39.1 deg, in the fovea 0.17, two losses). A far find is now
// taken only where a search of the pair has a region nearer than its surround at its disparity
// (patch_tracker README: loss); the target is found at a candidate instead. Measured: both jumps
// re-fixated (0.33 s median, 0.43 s max), rms 0.42 deg, in the fovea 1.0, no loss.
TEST(Fixation, AFarFindOnTheBackgroundIsNotTakenForTheTarget) {
  const auto r = run_generated(19, 10, 218);
  const auto& m = r["metrics"];
  EXPECT_GE(m["patch_far_finds_rejected"].get<double>(), 1);
  EXPECT_EQ(m["refixations_failed"].get<double>(), 0);
  EXPECT_EQ(m["losses"].get<double>(), 0);
  EXPECT_LE(m["gaze_error_deg_rms_tracking"].get<double>(), 0.6);
  EXPECT_GE(m["target_in_fovea_fraction_tracking"].get<double>(), 0.97);
}

// Seed 20's 027: a 0.37 x 0.40 m card steps from 1.58 m to 0.55 m at 1.94 s, where it covers
// about 400 x 400 px, more than half the view. The finder took a region that large for the
// background: the searches after the loss found nothing of it, and from 3.2 s the head fixated
// another place 43 deg away to the end (rms 36.1 deg, in the fovea 0.21, one loss). What is
// matched around the card lies farther, so it is now a candidate (components/finder README: an
// object near enough to fill half the view). Measured: found again and in the fovea from 3.0 s,
// rms 1.49 deg, in the fovea 0.91, no loss.
TEST(Fixation, ATargetSteppingSoNearThatItFillsHalfTheViewIsFoundAgain) {
  const auto r = run_generated(20, 27, 225);
  const auto& m = r["metrics"];
  EXPECT_EQ(m["losses"].get<double>(), 0);
  EXPECT_LE(m["gaze_error_deg_rms_tracking"].get<double>(), 2.0);
  EXPECT_GE(m["target_in_fovea_fraction_tracking"].get<double>(), 0.85);
}

// Seed 20's 020: a 0.39 m card 0.5 m away steps to 2.4 m at 1.70 s. The eyes verge after it;
// from the pair where they had halved its disparity (-118 px to -64 px), the right eye lost it
// and was searched where the last disparity put it, 50 px off. Its disparity was never measured
// again, the vergence held 6.7 deg off, and the scene was never acquired (with session 23's
// finder; 2.70 s before it, on another path). The eye is now searched at the last disparity less
// the eyes' own vergence since (patch_tracker README: one eye). Measured: acquired at 2.73 s, rms
// 0.53 deg, in the fovea 1.0, no loss.
TEST(Fixation, AnEyeThatLostTheTargetWhileTheEyesVergedFindsItAgain) {
  const auto r = run_generated(20, 20, 226);
  const auto& m = r["metrics"];
  EXPECT_GE(m["acquire_s"].get<double>(), 0);
  EXPECT_LE(m["acquire_s"].get<double>(), 3.0);
  EXPECT_EQ(m["losses"].get<double>(), 0);
  EXPECT_LE(m["gaze_error_deg_rms_tracking"].get<double>(), 0.8);
  EXPECT_GE(m["target_in_fovea_fraction_tracking"].get<double>(), 0.95);
}

// hal/sim/scenarios/cut_at_start.xml: the head starts looking 26 deg above a large near target
// (0.35 m at 0.65 m), whose upper third alone is in view. The search's region is that third, cut
// by the image's edge, and the saccade goes to its centre; once the head has landed the pair is
// searched again and the template seeded on the whole target (patch_tracker README: cut by the
// image's edge), centred in space: the card, seen from 15 cm above the point it faces, is larger
// above, and its box's centre is 12 px (1.3 deg) above its own. Measured: acquired at 0.73 s,
// rms 0.97 deg, in the fovea 1.0, no loss. With neither (session 19's code) it was never
// acquired: the gaze stayed on the upper part; seeded again but centred in the image, it was
// acquired at 0.87 s, rms 1.97 deg, in the fovea 0.72, with a loss.
TEST(Fixation, ATargetTheImagesEdgeCutsAtTheStartIsSeededAgainOnceInView) {
  const auto r = run_tracking(
      {{"scenario", std::string(FOVEA_SOURCE_DIR) + "/hal/sim/scenarios/cut_at_start.xml"},
       {"start_fixated", "false"}},
      186);
  const auto& m = r["metrics"];
  EXPECT_GE(m["patch_acquisitions"].get<double>(), 2);  // the first seed, and once in view
  EXPECT_GE(m["acquire_s"].get<double>(), 0);
  EXPECT_LE(m["acquire_s"].get<double>(), 0.9);
  EXPECT_LE(m["gaze_error_deg_rms_tracking"].get<double>(), 1.2);
  EXPECT_GE(m["target_in_fovea_fraction_tracking"].get<double>(), 0.99);
  EXPECT_EQ(m["losses"].get<double>(), 0);
}

// The report's scheme on the same generated scenes (--arg target=centroid): pan and tilt follow
// the zero-disparity mask's centroid, guided by the patch tracker, which acquires the target and
// finds it again (components/centroid README: guide). Before the guide the scheme acquired none of
// the 14 scenarios of seed 10 it was run on from a start that was not fixated, and from a fixated
// one it ran to the joint limits in 7 of 8 (gaze RMS 33-68 deg where measured). Measured, 011:
// acquired at 0.17 s; re-fixations 0.20 / 0.20 s; rms 0.73 deg (0.81 before session 20's guide,
// re-centred in space); in the fovea 0.99; vergence rms 0.004 deg (the report's log-polar
// disparity; 0.08 with the approach after the acquisition). 023: acquired at 0.17 s; rms 0.45 deg
// (0.33 before); in the fovea 1.0 (7 frames occluded). No loss in either.
TEST(Fixation, TheReportsCentroidSchemeGuidedByThePatchAcquiresAndRefixatesGeneratedScenes) {
  const auto run = [](int index, int domain) {
    return run_generated(10, index, domain, {{"target", "centroid"}});
  };
  {
    const auto r = run(11, 198);
    const auto& m = r["metrics"];
    EXPECT_GE(m["acquire_s"].get<double>(), 0);
    EXPECT_LE(m["acquire_s"].get<double>(), 0.3);
    EXPECT_EQ(m["refixations_failed"].get<double>(), 0);
    // 0.20 / 0.23 s until the patch tracker's re-centring took its full-resolution pass, which
    // moves the guide's point on the target, 0.37 / 0.50 s since (the issue: 0.8 s at the 95th).
    EXPECT_LE(m["refixation_s_max"].get<double>(), 0.55);
    EXPECT_LE(m["gaze_error_deg_rms_tracking"].get<double>(), 1.0);
    EXPECT_GE(m["target_in_fovea_fraction_tracking"].get<double>(), 0.97);
    EXPECT_LE(m["vergence_error_deg_rms_tracking"].get<double>(), 0.03);
    EXPECT_EQ(m["losses"].get<double>(), 0);
    // The mask's centroid, not the guide, is what the head followed most of the time.
    EXPECT_GE(m["centroid_zdf_frames"].get<double>(),
              3 * m["centroid_guided_frames"].get<double>());
  }
  {
    const auto r = run(23, 199);
    const auto& m = r["metrics"];
    EXPECT_GT(m["occluded_frames"].get<double>(), 0);
    EXPECT_GE(m["acquire_s"].get<double>(), 0);
    EXPECT_LE(m["acquire_s"].get<double>(), 0.3);
    EXPECT_LE(m["gaze_error_deg_rms_tracking"].get<double>(), 0.6);
    EXPECT_GE(m["target_in_fovea_fraction_tracking"].get<double>(), 0.98);
    EXPECT_EQ(m["losses"].get<double>(), 0);
    EXPECT_GE(m["centroid_zdf_frames"].get<double>(),
              10 * m["centroid_guided_frames"].get<double>());
  }
}

}  // namespace
}  // namespace fovea
