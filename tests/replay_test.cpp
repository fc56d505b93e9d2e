// fovea record and fovea replay through real DDS and the real plug-ins:
// - recording keeps up with the simulated head's 640x480 stereo at 30 Hz without drops, both as
//   raw images and as JPEG, and Foxglove's @mcap/core decodes every message of the files (the
//   file size per minute is printed: docs/monitoring.md quotes it);
// - deterministic replay: a lockstep run of config/sim_tracking.xml is recorded; the recording's
//   clock, images, joint states and ground truth are replayed in lockstep into the vision process
//   alone (the replayer in the simulator's place), and the joint commands it answers with are
//   the recorded ones, sample by sample, values and stamps.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "fovea/msg/cdr.hpp"
#include "mcap/mcap.hpp"
#include "test_util.hpp"

namespace fovea {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

// A fovea command run in the background, its output (stdout and stderr) in a file.
class Child {
 public:
  Child(const std::vector<std::string>& args, const std::string& log) : log_(log) {
    pid_ = fork();
    if (pid_ == 0) {
      FILE* out = std::fopen(log.c_str(), "w");
      dup2(fileno(out), 1);
      dup2(fileno(out), 2);
      std::vector<char*> argv;
      std::string cli = test::fovea_cli();
      argv.push_back(cli.data());
      for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
      argv.push_back(nullptr);
      execv(cli.c_str(), argv.data());
      _exit(127);
    }
  }
  ~Child() {
    if (pid_ > 0 && !exited_) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
  }
  std::string output() const {
    std::ifstream in(log_);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  }
  /// Waits until the output contains `text` (true) or the child ended or `timeout_s` passed.
  bool wait_for_output(const std::string& text, double timeout_s) {
    const auto end = Clock::now() + std::chrono::duration<double>(timeout_s);
    while (Clock::now() < end) {
      if (output().find(text) != std::string::npos) return true;
      if (exited()) return output().find(text) != std::string::npos;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return false;
  }
  bool exited() {
    if (exited_) return true;
    int status = 0;
    if (waitpid(pid_, &status, WNOHANG) == pid_) {
      exited_ = true;
      code_ = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    }
    return exited_;
  }
  /// Waits for the exit (SIGKILL after `timeout_s`); returns the exit code, -1 if killed.
  int wait(double timeout_s) {
    const auto end = Clock::now() + std::chrono::duration<double>(timeout_s);
    while (!exited() && Clock::now() < end)
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    if (!exited()) {
      ADD_FAILURE() << "still running after " << timeout_s << " s: " << output();
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
      exited_ = true;
    }
    return code_;
  }
  int interrupt(double timeout_s) {
    if (!exited()) kill(pid_, SIGINT);
    return wait(timeout_s);
  }

 private:
  std::string log_;
  pid_t pid_ = -1;
  bool exited_ = false;
  int code_ = -1;
};

nlohmann::json foxglove_read(const std::string& file) {
  const std::string node_dir = std::string(FOVEA_SOURCE_DIR) + "/tests/node";
  auto r = test::run_command("cd " + node_dir + " && /usr/bin/node mcap_check.js '" + file + "'");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  auto j = nlohmann::json::parse(r.output, nullptr, false);
  EXPECT_FALSE(j.is_discarded()) << r.output;
  return j;
}

// 30 Hz 640x480 BGR stereo from the test camera (cheap to make, so that the camera keeps its rate
// on 2 busy cores and what is measured is the recorder). Realistic file sizes come from
// cli/mcap/mcap_bench (photographs with noise) and a run of the simulated head
// (docs/monitoring.md).
std::string camera_graph(const test::TempDir& dir) {
  return dir.write("camera.xml", R"(<graph name="camera_only">
  <process name="camera">
    <component name="camera" plugin="test_pattern_camera">
      <param name="fps" value="30"/>
      <output port="stereo" topic="fovea/head/stereo"/>
    </component>
  </process>
</graph>
)");
}

void record_camera(const std::string& images, int domain) {
  test::TempDir dir;
  const std::string graph = camera_graph(dir);
  const std::string file = dir.path() + "/camera.mcap";
  Child rec({"record", "--out", file, "--domain", std::to_string(domain), "--images", images,
             "--type", "fovea/head/stereo=fovea::msg::StereoImage", "fovea/head/stereo"},
            dir.path() + "/record.log");
  ASSERT_TRUE(rec.wait_for_output("recording domain", 30)) << rec.output();
  Child camera({"run", graph, "--for", "6", "--domain", std::to_string(domain)},
               dir.path() + "/camera.log");
  EXPECT_EQ(camera.wait(120), 0) << camera.output();
  EXPECT_EQ(rec.interrupt(60), 0) << rec.output();
  const std::string out = rec.output();
  std::cout << out;
  EXPECT_NE(out.find("drops: 0 lost in DDS, 0 queue overflow"), std::string::npos) << out;

  mcap::Reader reader(file);
  std::map<std::string, std::uint64_t> counts;
  for (const auto& [id, n] : reader.statistics().channel_message_counts)
    counts[reader.channels().at(id).topic] = n;
  const std::string eye_topic = "fovea/head/stereo/left";
  std::uint64_t first = 0, last = 0;
  reader.read_messages([&](const mcap::MessageView& m) {
    if (m.channel.topic != eye_topic) return true;
    if (first == 0) first = m.message.log_time;
    last = m.message.log_time;
    return true;
  });
  const double frames = static_cast<double>(counts[eye_topic]);
  const double span_s = static_cast<double>(last - first) / 1e9;
  // The camera runs 6 s from its start; how much of that is recorded depends on how long discovery
  // took (96 frames once on a loaded machine). What must hold is the rate and no drop.
  EXPECT_GE(frames, 60) << "6 s at 30 Hz, less the start";
  if (span_s > 0) {
    EXPECT_NEAR(frames / span_s, 30, 3);
  }
  EXPECT_EQ(counts["fovea/head/stereo/right"], counts[eye_topic]);
  // Raw keeps the pair beside its eyes; JPEG replaces it.
  EXPECT_EQ(counts["fovea/head/stereo"], images == "raw" ? counts[eye_topic] : 0);
  std::cout << "images " << images << ": " << frames << " frames in " << span_s << " s, "
            << static_cast<double>(reader.file_size()) / 1e6
            << " MB (a test pattern: it compresses far better than a camera's images)\n";

  const auto fox = foxglove_read(file);
  EXPECT_EQ(fox["messages"], reader.statistics().message_count);
  const auto& left = fox["channels"][eye_topic];
  ASSERT_TRUE(left.is_object()) << fox.dump();
  EXPECT_EQ(left["count"], counts[eye_topic]);
  if (images == "jpeg") {
    EXPECT_EQ(left["schema"], "foxglove::CompressedImage");
    EXPECT_EQ(left["last"]["format"], "jpeg");
  } else {
    EXPECT_EQ(left["schema"], "foxglove::RawImage");
    EXPECT_EQ(left["last"]["width"], 640);
    EXPECT_EQ(left["last"]["encoding"], "bgr8");
    EXPECT_EQ(fox["channels"]["fovea/head/stereo"]["last"]["width"], 640);
  }
}

TEST(Record, KeepsUpWithStereoAt30HzAsRawImages) { record_camera("raw", 210); }
TEST(Record, KeepsUpWithStereoAt30HzAsJpeg) { record_camera("jpeg", 213); }

struct Command {
  std::int64_t stamp_ns;
  std::vector<std::uint8_t> cdr;
  bool operator<(const Command& o) const {
    return std::tie(stamp_ns, cdr) < std::tie(o.stamp_ns, o.cdr);
  }
  bool operator==(const Command& o) const { return stamp_ns == o.stamp_ns && cdr == o.cdr; }
};

// The joint commands of a recording, by stamp; among equal stamps (vergence's and the tracker's
// answer to one image, whichever came first) by their bytes.
std::vector<Command> commands(const std::string& file) {
  mcap::Reader reader(file);
  std::vector<Command> out;
  reader.read_messages([&](const mcap::MessageView& m) {
    if (m.channel.topic != "fovea/head/joint_command") return true;
    msg::JointCommand c;
    EXPECT_TRUE(msg::from_cdr(m.message.data, c));
    out.push_back({c.hdr().stamp_ns(),
                   std::vector<std::uint8_t>(m.message.data.begin(), m.message.data.end())});
    return true;
  });
  std::sort(out.begin(), out.end());
  return out;
}

std::string describe(const std::vector<std::uint8_t>& cdr) {
  msg::JointCommand c;
  if (!msg::from_cdr(cdr, c)) return "(does not decode)";
  std::ostringstream s;
  s << "stamp " << c.hdr().stamp_ns() << " delivered " << c.hdr().delivered_ns() << " seq "
    << c.hdr().seq() << " frame " << c.hdr().frame_id().data() << " mode " << int(c.mode())
    << " joints " << int(c.joints()) << " pan " << c.pan() << " tilt " << c.tilt() << " verg "
    << c.left_vergence() << "/" << c.right_vergence();
  return s.str();
}

TEST(Replay, LockstepReproducesTheRecordedJointCommandsExactly) {
  test::TempDir dir;
  const std::string scenario =
      dir.write("short.xml", R"(<scenario name="short" duration_s="1.5" seed="3">
  <background texture="building.jpg" distance_m="5" width_m="12" height_m="9"/>
  <target texture="baboon.jpg" width_m="0.3" height_m="0.3" azimuth_deg="0" elevation_deg="8.6269" depth_m="1.0">
    <sinusoid field="azimuth_deg" start_s="0" end_s="1.5" amplitude="10" period_s="2"/>
    <sinusoid field="elevation_deg" start_s="0" end_s="1.5" amplitude="10" period_s="2" phase_deg="90"/>
  </target>
</scenario>
)");
  const std::string graph = std::string(FOVEA_SOURCE_DIR) + "/config/sim_tracking.xml";
  const std::vector<std::string> head_topics = {
      "--type", "fovea/clock=fovea::msg::ClockTick",
      "--type", "fovea/head/stereo=fovea::msg::StereoImage",
      "--type", "fovea/head/joint_state=fovea::msg::JointState",
      "--type", "fovea/sim/ground_truth=fovea::msg::HeadGroundTruth"};
  const std::string commands_type = "fovea/head/joint_command=fovea::msg::JointCommand";

  // 1. The original: the whole graph in lockstep (simulated head and vision), recorded.
  const std::string original = dir.path() + "/original.mcap";
  {
    std::vector<std::string> args = {"record",   "--out", original, "--domain",   "211",
                                     "--images", "off",   "--type", commands_type};
    args.insert(args.end(), head_topics.begin(), head_topics.end());
    for (const char* t : {"fovea/clock", "fovea/head/stereo", "fovea/head/joint_state",
                          "fovea/sim/ground_truth", "fovea/head/joint_command"})
      args.push_back(t);
    Child rec(args, dir.path() + "/record-original.log");
    ASSERT_TRUE(rec.wait_for_output("recording domain", 30)) << rec.output();
    Child run({"run", graph, "--domain", "211", "--arg", "clock=lockstep", "--arg",
               "scenario=" + scenario, "--report", dir.path() + "/original.json"},
              dir.path() + "/run-original.log");
    ASSERT_EQ(run.wait(300), 0) << run.output();
    ASSERT_EQ(rec.interrupt(60), 0) << rec.output();
    std::cout << rec.output();
  }
  {
    // The recording is complete from the first tick: the recorder was subscribed before the graph
    // started (--type), and matched before the head's first sample.
    mcap::Reader reader(original);
    std::uint64_t expected_tick = 0;
    bool contiguous = true;
    reader.read_messages([&](const mcap::MessageView& m) {
      if (m.channel.topic != "fovea/clock") return true;
      msg::ClockTick t;
      EXPECT_TRUE(msg::from_cdr(m.message.data, t));
      contiguous &= t.tick() == expected_tick++;
      return true;
    });
    ASSERT_TRUE(contiguous) << "the recording misses clock ticks";
    ASSERT_GT(expected_tick, 50u);
  }
  const auto recorded = commands(original);
  ASSERT_GT(recorded.size(), 40u) << "1.5 s at 30 Hz, two answers an image";

  // 2. The replay: the vision process alone, on another domain, the replayer in the head's place.
  const std::string replayed = dir.path() + "/replayed.mcap";
  {
    Child rec({"record", "--out", replayed, "--domain", "212", "--type", commands_type,
               "fovea/head/joint_command"},
              dir.path() + "/record-replay.log");
    ASSERT_TRUE(rec.wait_for_output("recording domain", 30)) << rec.output();
    Child vision({"run", graph, "--process", "vision", "--domain", "212", "--arg", "clock=lockstep",
                  "--arg", "scenario=" + scenario},
                 dir.path() + "/run-vision.log");
    ASSERT_TRUE(vision.wait_for_output("running graph", 60)) << vision.output();
    Child replay(
        {"replay", original, "--lockstep", "--domain", "212", "--wait", "30", "fovea/clock",
         "fovea/head/stereo", "fovea/head/joint_state", "fovea/sim/ground_truth"},
        dir.path() + "/replay.log");
    EXPECT_EQ(replay.wait(300), 0) << replay.output();
    std::cout << replay.output();
    EXPECT_NE(replay.output().find(" 0 answer timeouts"), std::string::npos) << replay.output();
    EXPECT_EQ(vision.interrupt(60), 0) << vision.output();
    EXPECT_EQ(rec.interrupt(60), 0) << rec.output();
  }
  const auto again = commands(replayed);
  ASSERT_EQ(again.size(), recorded.size());
  std::size_t same = 0;
  for (std::size_t i = 0; i < recorded.size(); ++i) {
    if (again[i] == recorded[i]) {
      ++same;
    } else if (recorded.size() - same < 5 + (recorded.size() - i)) {
      ADD_FAILURE() << "command " << i << " differs:\n  recorded " << describe(recorded[i].cdr)
                    << "\n  replayed " << describe(again[i].cdr);
    }
  }
  EXPECT_EQ(same, recorded.size());
  std::cout << same << " of " << recorded.size()
            << " joint commands identical (values and stamps)\n";
}

}  // namespace
}  // namespace fovea
