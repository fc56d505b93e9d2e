// The control components of issue 5 (zdf, centroid, lowpass, optical_flow, tracker, vergence)
// through the real loader and real DDS, in lockstep with test_logpolar_head: sim_head's renders
// as log-polar maps, a synthetic disparity, and scores computed from the ground truth.
#include <gtest/gtest.h>

#include <chrono>
#include <thread>

#include "fovea/runtime.hpp"
#include "hal/sim/head_kinematics.hpp"
#include "test_util.hpp"

namespace fovea {
namespace {

using namespace std::chrono_literals;
using Args = std::map<std::string, std::string>;

class Control : public ::testing::Test {
 protected:
  void SetUp() override {
    test::load_plugins(registry_);
    // The eyes sit above the base origin: the fixation tilt and vergence of a target 1 m ahead.
    const auto fix = hal::sim::HeadKinematics(hal::sim::HeadGeometry{}).fixation({0, 0, 1.0});
    fixation_tilt_deg_ = fix.joints_deg[hal::index(hal::Joint::tilt)];
    fixation_vergence_deg_ = fix.vergence_deg;
  }

  // A static target 1 m ahead (the baboon before a building), `duration_s` long.
  std::string scenario(double duration_s, double azimuth_deg = 0, double elevation_deg = 0) {
    return dir_.write(
        "s.xml",
        "<scenario name=\"control\" duration_s=\"" + std::to_string(duration_s) +
            "\">\n"
            "  <background texture=\"building.jpg\" distance_m=\"5\" width_m=\"12\" "
            "height_m=\"9\"/>\n"
            "  <target texture=\"baboon.jpg\" width_m=\"0.3\" height_m=\"0.3\" depth_m=\"1.0\""
            " azimuth_deg=\"" +
            std::to_string(azimuth_deg) + "\" elevation_deg=\"" + std::to_string(elevation_deg) +
            "\"/>\n</scenario>\n");
  }

  nlohmann::json run(Args args, int domain, std::chrono::milliseconds limit = 40s) {
    std::vector<Diagnostic> diagnostics;
    GraphSpec graph = read_graph(test::graphs_dir() + "/loop_control.xml", args, diagnostics);
    auto rc = validate_graph(graph, registry_, {}, "", diagnostics);
    for (const auto& d : diagnostics) ADD_FAILURE() << d.str();
    RunOptions o;
    o.domain = domain;
    o.output_dir = dir_.path();
    GraphRunner runner(graph, rc, "", o);
    const auto t0 = std::chrono::steady_clock::now();
    runner.start();
    while (runner.shutdown_requested().empty() && std::chrono::steady_clock::now() - t0 < limit) {
      std::this_thread::sleep_for(20ms);
    }
    runner.stop();
    return runner.report();
  }

  static double metric(const nlohmann::json& report, const char* name) {
    const auto& m = report["metrics"];
    return m.contains(name) ? m[name].get<double>() : std::nan("");
  }

  PluginRegistry registry_;
  test::TempDir dir_;
  double fixation_tilt_deg_ = 0, fixation_vergence_deg_ = 0;
};

TEST_F(Control, TheZdfMaskLiesOnTheFixatedTargetAndTheCentroidFollowsItsOffset) {
  // Fixated: eyes on the target, no controller (the head renders on its own clock).
  const Args fixated = {{"scenario", scenario(1.0)},
                        {"tilt_deg", std::to_string(fixation_tilt_deg_)},
                        {"vergence_deg", std::to_string(fixation_vergence_deg_)}};
  auto r = run(fixated, 71);
  EXPECT_GE(metric(r, "head_masks_scored"), 10) << r.dump(2);
  EXPECT_GT(metric(r, "head_mask_on_target_fraction"), 0.7) << r.dump(2);
  EXPECT_EQ(r["components"]["zdf"]["errors"].get<int>(), 0);

  // The same with grey cells: the MONO8 path reads them in place.
  Args mono = fixated;
  mono["encoding"] = "mono8";
  r = run(mono, 72);
  EXPECT_GT(metric(r, "head_mask_on_target_fraction"), 0.7) << r.dump(2);

  // Head turned right and down off the target: it appears left (x < 0) and up (y < 0) in the image;
  // then left and down the other way round.
  for (const auto& [pan, tilt_off, domain] :
       {std::tuple{4.0, -2.5, 73}, std::tuple{-3.0, 2.0, 74}}) {
    r = run({{"scenario", scenario(1.0)},
             {"pan_deg", std::to_string(pan)},
             {"tilt_deg", std::to_string(fixation_tilt_deg_ + tilt_off)},
             {"vergence_deg", std::to_string(fixation_vergence_deg_)}},
            domain);
    SCOPED_TRACE("pan " + std::to_string(pan) + ", tilt offset " + std::to_string(tilt_off));
    ASSERT_GE(metric(r, "head_centroids_scored"), 10) << r.dump(2);
    const double true_x = metric(r, "head_true_x_px_mean"),
                 true_y = metric(r, "head_true_y_px_mean");
    EXPECT_GT(std::abs(true_x), 20);
    EXPECT_GT(std::abs(true_y), 15);
    EXPECT_GT(metric(r, "head_centroid_x_px_mean") * true_x, 0) << r.dump(2);
    EXPECT_GT(metric(r, "head_centroid_y_px_mean") * true_y, 0) << r.dump(2);
  }
}

TEST_F(Control, VergenceCommandsBringTheDisparityToZeroInLockstep) {
  // Eyes parallel, target 1 m ahead: about 11 degrees to converge.
  auto r = run({{"scenario", scenario(1.5)},
                {"tilt_deg", std::to_string(fixation_tilt_deg_)},
                {"vergence", "true"},
                {"answers", "1"}},
               75);
  const double first = metric(r, "head_disparity_px_first"),
               last = metric(r, "head_disparity_px_last");
  EXPECT_GT(first, 50) << r.dump(2);
  EXPECT_LT(std::abs(last), 0.1) << r.dump(2);
  // Every frame was answered, in lockstep: 1.5 s at 30 Hz.
  EXPECT_EQ(metric(r, "head_frames"), 46);
  EXPECT_EQ(metric(r, "vergence_commands"), 46);
  EXPECT_NEAR(metric(r, "vergence_setpoint_deg"), fixation_vergence_deg_, 0.2);
}

TEST_F(Control, TheDepthRateFeedForwardFollowsAnApproachInLockstep) {
  // The target comes from 1.5 m to 0.6 m in 1.7 s (0.53 m/s), still moving at the end, the eyes
  // verged on it at the start: P control lags by rate / kp (16 deg/s at 0.6 m, kp 7 /s: 2.4 deg,
  // 22 px of disparity); with the rate's fit (rate_window_s) the eyes keep up.
  const std::string approach = dir_.write(
      "approach.xml",
      "<scenario name=\"approach\" duration_s=\"2.0\">\n"
      "  <background texture=\"building.jpg\" distance_m=\"5\" width_m=\"12\" height_m=\"9\"/>\n"
      "  <target texture=\"baboon.jpg\" width_m=\"0.3\" height_m=\"0.3\" depth_m=\"1.5\">\n"
      "    <ramp start_s=\"0.3\" end_s=\"2.0\" depth_m=\"0.6\"/>\n"
      "  </target>\n</scenario>\n");
  const hal::sim::HeadKinematics kin{hal::sim::HeadGeometry{}};
  const hal::sim::Fixation start = kin.fixation({0.0, 0.0, 1.5});
  double lag_px[2] = {0, 0};
  for (int with_rate = 0; with_rate < 2; ++with_rate) {
    auto r = run({{"scenario", approach},
                  {"tilt_deg", std::to_string(start.joints_deg[hal::index(hal::Joint::tilt)])},
                  {"vergence_deg", std::to_string(start.vergence_deg)},
                  {"vergence", "true"},
                  {"vergence_rate_window_s", with_rate ? "0.2" : "0"},
                  {"answers", "1"}},
                 144 + with_rate);
    EXPECT_EQ(metric(r, "vergence_commands"), metric(r, "head_frames")) << r.dump(2);
    lag_px[with_rate] = metric(r, "head_disparity_px_last");
    if (with_rate) {
      EXPECT_GT(metric(r, "vergence_rate_deg_s"), 8.0) << r.dump(2);
    }
  }
  RecordProperty("p_lag_px", std::to_string(lag_px[0]));
  RecordProperty("feedforward_lag_px", std::to_string(lag_px[1]));
  std::printf(
      "approach to 0.6 m at 0.53 m/s: disparity at the end, P %.1f px, with the rate %.1f px\n",
      lag_px[0], lag_px[1]);
  EXPECT_GT(lag_px[0], 10.0);  // nearer than the fixation: positive
  EXPECT_LT(std::abs(lag_px[1]), 0.3 * lag_px[0]);
}

TEST_F(Control, TheTrackerTurnsPanAndTiltOntoTheTargetWhileVergenceHoldsIt) {
  // The target 3 degrees right of and 2 above the head's initial gaze, eyes verged at its depth;
  // tracker and vergence both answer every frame.
  auto r = run({{"scenario", scenario(2.0, 3.0, 2.0)},
                {"tilt_deg", std::to_string(fixation_tilt_deg_)},
                {"vergence_deg", std::to_string(fixation_vergence_deg_)},
                {"tracker", "true"},
                {"vergence", "true"},
                {"answers", "2"}},
               76);
  EXPECT_EQ(metric(r, "head_frames"), 61) << r.dump(2);
  EXPECT_EQ(metric(r, "tracker_commands"), 61);
  EXPECT_EQ(metric(r, "vergence_commands"), 61);
  // Pan and tilt turned towards the fixation angles and stayed near them (no oscillation). How
  // near is the ZDF centroid's doing: it lags the target towards the image centre while the fovea
  // is on the target, and has a texture bias of about 0.9 deg upwards here
  // (components/centroid/README.md), so the loop stops 10-20 px off.
  const double pan = metric(r, "head_pan_deg_last"), fix_pan = metric(r, "head_fixation_pan_deg");
  const double tilt = metric(r, "head_tilt_deg_last"),
               fix_tilt = metric(r, "head_fixation_tilt_deg");
  EXPECT_GT(pan, 0.4 * fix_pan) << r.dump(2);
  EXPECT_LT(pan, 1.3 * fix_pan);
  EXPECT_GT(tilt, fixation_tilt_deg_ + 0.4 * (fix_tilt - fixation_tilt_deg_));
  EXPECT_LT(std::abs(tilt - fix_tilt), 2.0);
  const double first = metric(r, "head_offset_px_first"), last = metric(r, "head_offset_px_last");
  EXPECT_GT(first, 25);
  EXPECT_LT(last, 0.8 * first);
  EXPECT_GT(metric(r, "tracker_flow_observations"), 10);  // optical_flow's velocities reached it
  EXPECT_GT(metric(r, "flow_valid_frames"), 10);
  EXPECT_LT(std::abs(metric(r, "head_disparity_px_last")), 2.0);
  for (const char* c : {"zdf", "centroid", "lowpass", "flow", "tracker", "vergence"}) {
    EXPECT_EQ(r["components"][c]["errors"].get<int>(), 0) << c;
  }
}

TEST(ControlCli, PluginsDocumentsEveryControlComponentsParameters) {
  const std::map<std::string, std::vector<std::string>> params = {
      {"vergence",
       {"focal_length_px", "image_width_px", "kp_per_s", "ki_per_s2", "integral_limit_deg_s",
        "integration_zone_deg", "max_velocity_deg_s", "min_vergence_deg", "max_vergence_deg",
        "max_lead_deg", "deadband_deg", "rate_window_s", "rate_gate_deg", "rate_min_samples",
        "max_rate_deg_s", "min_confidence", "fovea::msg::Disparity"}},
      {"zdf",
       {"quality_threshold", "similarity_s0", "profile", "decay_rings", "min_neighbours", "close",
        "fovea::msg::LogPolarMask"}},
      {"centroid",
       {"min_area_px", "half_confidence_area_px", "focal_length_px", "fovea::msg::TargetEstimate"}},
      {"lowpass", {"time_constant_s", "filtered"}},
      {"optical_flow",
       {"spatial_smoothing", "time_smoothing", "min_gradient", "mask_dilation_cells", "min_cells",
        "robust_iterations", "min_eigen_ratio", "fovea::msg::ImageVelocity"}},
      {"tracker",
       {"mode",
        "model",
        "focal_length_px",
        "position_gain_per_s",
        "max_velocity_deg_s",
        "actuation_latency_s",
        "process_noise_deg2_s3",
        "jerk_noise_deg2_s5",
        "centroid_noise_deg",
        "flow_noise_deg_s",
        "initial_rate_sigma_deg_s",
        "centroid_time_constant_s",
        "flow_feedforward",
        "saccade_threshold_deg",
        "saccade_inhibition_s",
        "saccade_velocity_deg_s",
        "saccade_acceleration_deg_s2",
        "lost_timeout_s",
        "pan_min_deg",
        "pan_max_deg",
        "tilt_min_deg",
        "tilt_max_deg",
        "pursuit_command",
        "predictive, reactive"}},
  };
  for (const auto& [plugin, names] : params) {
    const auto r = test::run_command(test::fovea_cli() + " plugins " + plugin);
    EXPECT_EQ(r.exit_code, 0) << r.output;
    for (const auto& n : names)
      EXPECT_NE(r.output.find(n), std::string::npos) << plugin << ": " << n << "\n" << r.output;
  }
}

}  // namespace
}  // namespace fovea
