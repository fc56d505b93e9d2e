// Malformed samples from a foreign writer (issue 12 §4): the tracking graph with its real plug-ins
// on the system clock, and a raw writer of the observation API that publishes on its topics stereo
// pairs whose sizes disagree with their header, NaN and infinite joint commands, joint states,
// disparities and targets, out-of-range commands and stamps from the future. The runtime's reader
// ports refuse each (msg::invalid_reason, one check per message type) and count it in the status
// of the component that would have read it; nothing crashes and the head stays within its limits.
// Domain 112.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <fstream>
#include <functional>
#include <iostream>
#include <limits>
#include <map>
#include <mutex>
#include <thread>

#include <nlohmann/json.hpp>

#include "fovea/msg/cdr.hpp"
#include "fovea/msg/validate.hpp"
#include "fovea/observe.hpp"
#include "test_util.hpp"

namespace fovea {
namespace {

using namespace std::chrono_literals;
using test::FoveaProcess;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();
// hdr.seq of the joint states this test writes, which its own reader also receives.
constexpr std::uint64_t kForeignSeq = 0xBADBADBAD;

using test::wait_for;

std::int64_t system_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

msg::JointCommand command(double pan, double tilt = 0) {
  msg::JointCommand c;
  c.mode(msg::MODE_POSITION);
  c.joints(msg::JOINT_PAN | msg::JOINT_TILT);
  c.pan(pan);
  c.tilt(tilt);
  return c;
}

TEST(Validate, EachMessageTypesCheckNamesTheField) {
  auto image = std::make_unique<msg::StereoImage>();
  image->width(640);
  image->height(480);
  EXPECT_EQ(msg::invalid_reason(*image, 0), nullptr);
  image->width(641);  // 641 * 480 * 3 bytes do not fit
  EXPECT_STREQ(
      msg::invalid_reason(*image, 0),
      "width * height * channels is larger than the image arrays (640x480 BGR8; HD 1920x1080)");
  image->width(4'000'000'000u);  // no overflow of 32 bits either
  image->height(4'000'000'000u);
  EXPECT_NE(msg::invalid_reason(*image, 0), nullptr);
  image->width(0);
  EXPECT_NE(msg::invalid_reason(*image, 0), nullptr);
  EXPECT_EQ(msg::invalid_reason(command(10), 0), nullptr);
  EXPECT_NE(msg::invalid_reason(command(kNaN), 0), nullptr);
  EXPECT_NE(msg::invalid_reason(command(0, kInf), 0), nullptr);
  EXPECT_NE(msg::invalid_reason(command(1e6), 0), nullptr);
  auto future = command(0);
  future.hdr().stamp_ns(system_ns() + 2'000'000'000);
  EXPECT_STREQ(msg::invalid_reason(future, system_ns()),
               "hdr.stamp_ns is more than 1 s ahead of the reader's clock");
  EXPECT_EQ(msg::invalid_reason(future, 0), nullptr);  // a simulated clock that has not started
  msg::Disparity d;
  d.channel_count(513);
  EXPECT_STREQ(msg::invalid_reason(d, 0), "channel_count is larger than 512");
  // A channel the estimator did not score carries NaN in the curve (vision.idl): a valid sample,
  // which the disparity component sends for a view with few matching cells. Rejecting it left a
  // lockstep vergence controller without its frame's disparity (lockstep_timeouts).
  d.channel_count(2);
  d.curve()[1] = static_cast<float>(kNaN);
  EXPECT_EQ(msg::invalid_reason(d, 0), nullptr);
  d.curve()[1] = static_cast<float>(kInf);
  EXPECT_STREQ(msg::invalid_reason(d, 0), "curve has an infinite value");
  d.curve()[1] = 0.5f;
  d.channel_px()[0] = static_cast<float>(kNaN);
  EXPECT_STREQ(msg::invalid_reason(d, 0), "channel_px has a NaN or infinite value");
  ASSERT_NE(msg::validator_for("fovea::msg::JointState"), nullptr);
  msg::JointState s;
  s.tilt_deg_s(kNaN);
  EXPECT_NE(msg::validator_for("fovea::msg::JointState")(&s, 0), nullptr);
}

TEST(Malformed, AForeignWritersBadSamplesAreRejectedAndCountedAndTheHeadStaysInItsLimits) {
  test::TempDir dir;
  const std::string report = dir.path() + "/report.json";
  // A static target for a minute (the shipped scenarios end within 20 s, and the head with them).
  const std::string scenario = dir.write(
      "still.xml",
      std::string(R"(<scenario name="still" duration_s="60" seed="1">
  <background texture=")") +
          FOVEA_OPENCV_DATA + R"(/building.jpg" distance_m="5" width_m="12" height_m="9"/>
  <target texture=")" +
          FOVEA_OPENCV_DATA +
          R"(/baboon.jpg" width_m="0.3" height_m="0.3" azimuth_deg="0" elevation_deg="0" depth_m="1.0"/>
</scenario>
)");
  FoveaProcess graph({"run", std::string(FOVEA_SOURCE_DIR) + "/config/sim_tracking.xml", "--domain",
                      "112", "--for", "60", "--report", report, "--arg", "scenario=" + scenario});
  observe::Observer foreign({.domain = 112, .name = "fovea/malformed-test", .profiles_file = "", .discovery_server = ""});

  std::mutex mutex;
  double max_abs_pan = 0, max_abs_tilt = 0;
  int states = 0;
  bool all_finite = true;
  auto state_reader = foreign.subscribe(
      "fovea/head/joint_state", "fovea::msg::JointState", {.reliable = false, .depth = 8},
      [&](const observe::Sample& s) {
        msg::JointState st;
        if (!msg::from_cdr(s.cdr, st)) return;
        if (st.hdr().seq() == kForeignSeq) return;  // our own
        std::lock_guard lock(mutex);
        ++states;
        all_finite = all_finite && std::isfinite(st.pan_deg()) && std::isfinite(st.tilt_deg());
        max_abs_pan = std::max(max_abs_pan, std::abs(st.pan_deg()));
        max_abs_tilt = std::max(max_abs_tilt, std::abs(st.tilt_deg()));
      });
  // The errors each component's status counts (a rejected sample is one).
  std::map<std::string, std::uint64_t> errors;
  auto status_reader =
      foreign.subscribe("fovea/status", "fovea::msg::ComponentStatus",
                        {.reliable = true, .depth = 1}, [&](const observe::Sample& s) {
                          msg::ComponentStatus status;
                          if (!msg::from_cdr(s.cdr, status)) return;
                          std::lock_guard lock(mutex);
                          errors[status.component_name().data()] = status.errors();
                        });
  auto stereo = foreign.advertise("fovea/head/stereo", "fovea::msg::StereoImage");
  auto commands = foreign.advertise("fovea/head/joint_command", "fovea::msg::JointCommand");
  auto joint_state = foreign.advertise("fovea/head/joint_state", "fovea::msg::JointState");
  // The disparity vergence reads in the default (patch) scheme: the patch's own.
  auto disparity = foreign.advertise("fovea/vision/patch_disparity", "fovea::msg::Disparity");
  auto target = foreign.advertise("fovea/vision/target_patch", "fovea::msg::TargetEstimate");
  // retina, patch and evaluator read stereo; vergence, patch, tracker and evaluator joint states.
  ASSERT_TRUE(wait_for(
      [&] {
        return stereo->matched_readers() >= 3 && commands->matched_readers() >= 1 &&
               joint_state->matched_readers() >= 4 && disparity->matched_readers() >= 1 &&
               target->matched_readers() >= 2;
      },
      30s));
  ASSERT_TRUE(wait_for(
      [&] {
        std::lock_guard lock(mutex);
        return states >= 10;
      },
      30s));

  auto wide = std::make_unique<msg::StereoImage>();
  wide->width(10000);  // 10000 x 480 BGR8: far more than the arrays hold
  wide->height(480);
  auto bad_encoding = std::make_unique<msg::StereoImage>();
  bad_encoding->width(640);
  bad_encoding->height(480);
  bad_encoding->encoding(7);
  const auto wide_cdr = msg::to_cdr(*wide), bad_encoding_cdr = msg::to_cdr(*bad_encoding);
  msg::JointState nan_state;
  nan_state.enabled(true);
  nan_state.homed(true);
  nan_state.pan_deg(kNaN);
  nan_state.hdr().seq(kForeignSeq);
  msg::Disparity nan_disparity;
  nan_disparity.disparity_px(static_cast<float>(kNaN));
  nan_disparity.confidence(1);
  msg::TargetEstimate nan_target;
  nan_target.valid(true);
  nan_target.azimuth_deg(static_cast<float>(kInf));
  nan_target.confidence(1);
  // Beyond the simulated head's limits (pan +-60 deg, tilt +-30) but possible angles: the head's
  // SafetyGuard clamps them (hal/sim/sim_head_motors.cpp default_head_limits).
  const auto beyond_limits = msg::to_cdr(command(80, -80));

  for (int i = 0; i < 40; ++i) {
    stereo->write(i % 2 ? wide_cdr : bad_encoding_cdr, 0);
    commands->write(msg::to_cdr(command(kNaN)), 0);
    commands->write(msg::to_cdr(command(0, kInf)), 0);
    commands->write(msg::to_cdr(command(1e6)), 0);
    auto future = command(30);
    future.hdr().stamp_ns(system_ns() + 3600'000'000'000);  // an hour ahead
    commands->write(msg::to_cdr(future), 0);
    nan_state.hdr().stamp_ns(system_ns());
    joint_state->write(msg::to_cdr(nan_state), 0);
    disparity->write(msg::to_cdr(nan_disparity), 0);
    target->write(msg::to_cdr(nan_target), 0);
    std::this_thread::sleep_for(25ms);
  }
  // The retina (nice 19 in this graph) and the patch take the newest pair only: on a machine busy
  // enough, the head's pairs at 30 Hz pushed all 40 bad ones out of their history before a step
  // took one (CI: the retina stepped 29 times in 6 s and rejected none). Bad pairs go on until
  // both have counted one, or for 30 s.
  int bad_pairs = 0;
  ASSERT_TRUE(wait_for(
      [&] {
        stereo->write(++bad_pairs % 2 ? wide_cdr : bad_encoding_cdr, 0);
        std::lock_guard lock(mutex);
        return errors["retina"] >= 1 && errors["patch"] >= 1;
      },
      30s))
      << "the retina and the patch did not both reject a bad pair in 30 s";
  // Then commands beyond the limits at 200 Hz for 1.5 s, far more often than the tracker's 30 Hz:
  // the head goes where they send it, as far as its limits let it.
  for (int i = 0; i < 300; ++i) {
    commands->write(beyond_limits, 0);
    std::this_thread::sleep_for(5ms);
  }
  std::this_thread::sleep_for(300ms);
  {
    std::lock_guard lock(mutex);
    EXPECT_TRUE(all_finite);
    // The head never left its limits (the clamped commands pushed it to them).
    EXPECT_LE(max_abs_pan, 60.0 + 1e-9);
    EXPECT_LE(max_abs_tilt, 30.0 + 1e-9);
    // How near the limits the head came depends on how the tracker's own commands (30 Hz, at the
    // target) interleaved with these: 60 deg in one run, 6.7 in another on a loaded machine.
    std::cerr << "the head's largest |pan|: " << max_abs_pan << " deg\n";
  }
  EXPECT_EQ(graph.wait(0s), -1) << "the graph's process ended during the malformed samples";
  graph.stop();

  std::ifstream in(report);
  ASSERT_TRUE(in.good()) << "no report: the graph did not shut down cleanly";
  const auto parsed = nlohmann::json::parse(in, nullptr, /*allow_exceptions=*/false);
  ASSERT_TRUE(parsed.is_object() && parsed.contains("components"))
      << "the report is not a run report";
  const auto components = parsed["components"];
  for (const char* c : {"head", "retina", "patch", "vergence", "tracker"})
    ASSERT_TRUE(components.contains(c)) << c;
  auto rejected = [&](const std::string& component, const std::string& input) -> std::uint64_t {
    const auto& c = components[component];
    if (!c.contains("rejected_by_input") || !c["rejected_by_input"].contains(input)) return 0;
    return c["rejected_by_input"][input]["count"].get<std::uint64_t>();
  };
  EXPECT_GE(rejected("retina", "stereo"), 1u) << components["retina"].dump(2);
  EXPECT_GE(rejected("patch", "stereo"), 1u) << components["patch"].dump(2);
  // NaN, infinite, 1e6 deg and the stamp an hour ahead: 4 kinds, 40 of each.
  EXPECT_GE(rejected("head", "command"), 4u) << components["head"].dump(2);
  EXPECT_GE(rejected("vergence", "joint_state"), 1u) << components["vergence"].dump(2);
  EXPECT_GE(rejected("vergence", "disparity"), 1u) << components["vergence"].dump(2);
  EXPECT_GE(rejected("tracker", "target"), 1u) << components["tracker"].dump(2);
  EXPECT_GE(components["head"]["errors"].get<std::uint64_t>(), rejected("head", "command"));
  EXPECT_NE(components["head"]
                .value("last_rejection", std::string())
                .find("input 'command' (topic fovea/head/joint_command)"),
            std::string::npos)
      << components["head"].dump(2);
}

}  // namespace
}  // namespace fovea
