// DDS Security end to end (issue 12 §5): credentials from scripts/make-certs, the tracking graph
// secured by one graph argument as two OS processes (head, vision) in lockstep, and participants
// that do not belong: one without credentials, one whose certificate another CA signed. Neither
// reads the stereo stream nor moves the head with its JointCommands, while the secured loop keeps
// tracking as well as lockstep tracks; the graph's own monitor identity reads the stream and the
// operator's command writer matches the head (so the refusals are the security's doing). Each
// identity's permissions grant what the graph uses and no more (make-certs --graph): the monitor
// cannot command the head, the vision process's identity cannot write the head's topics, and a
// process whose permissions leave out a topic it uses does not start. Domains 110-111.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <fstream>
#include <functional>
#include <mutex>
#include <thread>

#include <nlohmann/json.hpp>

#include "fovea/msg/cdr.hpp"
#include "fovea/observe.hpp"
#include "test_util.hpp"

namespace fovea {
namespace {

using namespace std::chrono_literals;
using test::FoveaProcess;

using test::wait_for;

std::string make_certs() {
  return "FOVEA=" + test::fovea_cli() + " " + std::string(FOVEA_SOURCE_DIR) + "/scripts/make-certs";
}
std::string tracking_graph() { return std::string(FOVEA_SOURCE_DIR) + "/config/sim_tracking.xml"; }

// What a participant saw of the graph's head: stereo pairs and the pan joint's range.
struct HeadWatch {
  std::atomic<int> stereo{0};
  std::atomic<int> joint_states{0};
  std::mutex mutex;
  double max_abs_pan_deg = 0;
  double last_pan_deg = 0;
  std::unique_ptr<observe::RawReader> stereo_reader, state_reader;

  HeadWatch(observe::Observer& o) {
    stereo_reader = o.subscribe("fovea/head/stereo", "fovea::msg::StereoImage", {},
                                [this](const observe::Sample&) { stereo.fetch_add(1); });
    state_reader = o.subscribe("fovea/head/joint_state", "fovea::msg::JointState",
                               {.reliable = false, .depth = 8}, [this](const observe::Sample& s) {
                                 msg::JointState state;
                                 if (!msg::from_cdr(s.cdr, state)) return;
                                 std::lock_guard lock(mutex);
                                 max_abs_pan_deg =
                                     std::max(max_abs_pan_deg, std::abs(state.pan_deg()));
                                 last_pan_deg = state.pan_deg();
                                 joint_states.fetch_add(1);
                               });
  }
  void reset_pan() {
    std::lock_guard lock(mutex);
    max_abs_pan_deg = 0;
  }
  double max_abs_pan() {
    std::lock_guard lock(mutex);
    return max_abs_pan_deg;
  }
  double last_pan() {
    std::lock_guard lock(mutex);
    return last_pan_deg;
  }
};

// Far outside where the head tracks sinusoid.xml's target (+-10 deg), inside its pan limits.
std::vector<std::uint8_t> pan_command(double pan_deg) {
  msg::JointCommand c;
  c.mode(msg::MODE_POSITION);
  c.joints(msg::JOINT_PAN);
  c.pan(pan_deg);
  return msg::to_cdr(c);
}

// Publishes `cdr` at 100 Hz for `duration`.
void hammer(observe::RawWriter& writer, const std::vector<std::uint8_t>& cdr,
            std::chrono::milliseconds duration) {
  const auto until = std::chrono::steady_clock::now() + duration;
  while (std::chrono::steady_clock::now() < until) {
    writer.write(cdr, 0);
    std::this_thread::sleep_for(10ms);
  }
}

TEST(Security, MakeCertsIsIdempotentAndRefusesBadArguments) {
  test::TempDir dir;
  const auto first = test::run_command(make_certs() + " " + dir.path() + "/c --process head");
  ASSERT_EQ(first.exit_code, 0) << first.output;
  const std::string before = test::read_file(dir.path() + "/c/head/cert.pem");
  const auto again =
      test::run_command(make_certs() + " " + dir.path() + "/c --process head --process vision");
  ASSERT_EQ(again.exit_code, 0) << again.output;
  EXPECT_EQ(before, test::read_file(dir.path() + "/c/head/cert.pem"));  // kept, not made anew
  EXPECT_EQ(again.output.find("head/cert.pem"), std::string::npos) << again.output;
  EXPECT_NE(again.output.find("vision/cert.pem"), std::string::npos) << again.output;
  const auto bad = test::run_command(make_certs() + " " + dir.path() + "/c --process ../x");
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_NE(bad.output.find("--process '../x' is not a valid process name"), std::string::npos)
      << bad.output;
}

// The line of `file` that contains `text` (1-based), or 0.
int line_of(const std::string& file, const std::string& text) {
  std::ifstream in(file);
  std::string line;
  for (int n = 1; std::getline(in, line); ++n) {
    if (line.find(text) != std::string::npos) return n;
  }
  return 0;
}

// The <publish> (or <subscribe>) part of a permissions document.
std::string section(const std::string& xml, const std::string& kind) {
  const auto begin = xml.find("<" + kind + ">");
  if (begin == std::string::npos) return "";
  return xml.substr(begin, xml.find("</" + kind + ">", begin) - begin);
}

TEST(Security, MakeCertsGrantsEachProcessOfAGraphWhatItUsesAndTheRuntimeChecksIt) {
  test::TempDir dir;
  const std::string certs = dir.path() + "/certs";
  auto r = test::run_command(make_certs() + " " + certs + " --graph " + tracking_graph());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  // The vision process commands the head and reads its images, and may not write what the head
  // writes; the head reads its commands only (on the system clock); the monitor publishes nothing.
  const std::string vision = test::read_file(certs + "/vision/permissions.xml");
  EXPECT_NE(section(vision, "publish").find("<topic>fovea/head/joint_command</topic>"),
            std::string::npos)
      << vision;
  EXPECT_EQ(section(vision, "publish").find("fovea/head/joint_state"), std::string::npos) << vision;
  EXPECT_EQ(section(vision, "publish").find("fovea/head/stereo"), std::string::npos) << vision;
  EXPECT_NE(section(vision, "subscribe").find("<topic>fovea/head/stereo</topic>"),
            std::string::npos)
      << vision;
  EXPECT_EQ(vision.find("<topic>*</topic>"), std::string::npos) << vision;
  const std::string head = test::read_file(certs + "/head/permissions.xml");
  const std::string head_reads = section(head, "subscribe");
  EXPECT_NE(head_reads.find("<topic>fovea/head/joint_command</topic>"), std::string::npos) << head;
  EXPECT_EQ(head_reads.find("<topic>", head_reads.find("<topic>") + 1), std::string::npos) << head;
  const std::string monitor = test::read_file(certs + "/monitor/permissions.xml");
  EXPECT_EQ(section(monitor, "publish"), "") << monitor;
  EXPECT_NE(section(monitor, "subscribe").find("<topic>*</topic>"), std::string::npos) << monitor;
  EXPECT_NE(section(test::read_file(certs + "/operator/permissions.xml"), "publish")
                .find("<topic>*</topic>"),
            std::string::npos);

  // Again: nothing changes. Other arguments: only what they change is signed anew.
  r = test::run_command(make_certs() + " " + certs + " --graph " + tracking_graph());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(r.output, "");
  r = test::run_command(make_certs() + " " + certs + " --graph " + tracking_graph() +
                        " --arg target=centroid");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find(certs + "/vision/permissions.smime"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find(certs + "/head/"), std::string::npos) << r.output;
  r = test::run_command(make_certs() + " " + certs + " --graph " + tracking_graph() +
                        " --arg nosuch=1");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("unknown arg 'nosuch'"), std::string::npos) << r.output;

  // Lockstep needs the clock, which the system clock's permissions do not grant: the process does
  // not start and says which topic, why and where.
  ASSERT_EQ(
      test::run_command(make_certs() + " " + certs + " --graph " + tracking_graph()).exit_code, 0);
  r = test::run_command(
      test::fovea_cli() + " run " + tracking_graph() +
      " --process vision --domain 111 --for 5 --arg clock=lockstep --arg security=" + certs);
  EXPECT_NE(r.exit_code, 0);
  const std::string clock_line =
      "sim_tracking.xml:" + std::to_string(line_of(tracking_graph(), "<clock source=\"topic\""));
  EXPECT_NE(r.output.find(clock_line +
                          ": DDS Security: identity 'vision' may not subscribe to 'fovea/clock' "
                          "(the runtime's graph clock"),
            std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("the permissions '" + certs +
                          "/vision/permissions.smime' do not grant 2 topics"),
            std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("did not start"), std::string::npos) << r.output;
}

// The runtime's check reads a permissions document as Fast DDS 2.9 does: the first rule whose
// domains hold the domain and whose topic expressions match the topic decides; when none does the
// endpoint is refused, whatever the grant's <default> says (Fast DDS 2.9 reads <default> for
// nothing else: with the check below taken out, its own refusal said "fovea/status topic not found
// in allow rule" on a domain whose rules did not name it, under <default>ALLOW</default>).
TEST(Security, PermissionsRulesAreReadInOrderWithTheirDomainsAsFastDdsReadsThem) {
  test::TempDir dir;
  const std::string certs = dir.path() + "/certs";
  ASSERT_EQ(test::run_command(make_certs() + " " + certs + " --process head").exit_code, 0);
  const std::string xml = test::read_file(certs + "/head/permissions.xml");
  const auto rule_begin = xml.find("      <allow_rule>");
  const std::string deny_default = "<default>DENY</default>";
  const auto rule_end = xml.find(deny_default);
  ASSERT_NE(rule_begin, std::string::npos);
  const std::string rules = R"(      <allow_rule>
        <domains><id>112</id></domains>
        <publish><topics><topic>fovea/head/joint_state</topic></topics></publish>
      </allow_rule>
      <deny_rule>
        <domains><id_range><min>100</min><max>111</max></id_range></domains>
        <publish><topics><topic>fovea/head/joint_?tate</topic></topics></publish>
      </deny_rule>
      <allow_rule>
        <domains><id_range><min>111</min><max>112</max></id_range></domains>
        <publish><topics><topic>*</topic></topics></publish>
        <subscribe><topics><topic>fovea/head/*</topic></topics></subscribe>
      </allow_rule>
      <default>ALLOW</default>)";
  std::ofstream(certs + "/head/permissions.xml")
      << xml.substr(0, rule_begin) + rules + xml.substr(rule_end + deny_default.size());
  const auto signed_ =
      test::run_command("openssl smime -sign -text -in " + certs + "/head/permissions.xml -out " +
                        certs + "/head/permissions.smime -signer " + certs +
                        "/permissions_ca.pem -inkey " + certs + "/private/permissions_ca.key");
  ASSERT_EQ(signed_.exit_code, 0) << signed_.output;
  auto run_head = [&](int domain) {
    return test::run_command(test::fovea_cli() + " run " + tracking_graph() +
                             " --process head --domain " + std::to_string(domain) +
                             " --for 1 --arg security=" + certs);
  };
  // 111: the deny rule comes before the rule that allows everything.
  auto r = run_head(111);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find(
                "identity 'head' may not publish 'fovea/head/joint_state' (component 'head' output "
                "'joint_state') on domain 111"),
            std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("do not grant 1 topic that"), std::string::npos) << r.output;
  // 112: the first rule allows the joint states, the third the rest; Fast DDS agrees (the head
  // runs, every endpoint made).
  r = run_head(112);
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(r.output.find("may not"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("SECURITY"), std::string::npos) << r.output;
  // 113: no rule holds the domain, and <default>ALLOW</default> does not let anything in.
  r = run_head(113);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("identity 'head' may not subscribe to 'fovea/head/joint_command'"),
            std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("do not grant 6 topics that"), std::string::npos) << r.output;
}

TEST(Security, MissingOrForeignCredentialsStopTheStartWithTheFileNamed) {
  test::TempDir dir;
  const std::string certs = dir.path() + "/certs", other = dir.path() + "/other";
  ASSERT_EQ(test::run_command(make_certs() + " " + certs + " --process head").exit_code, 0);
  ASSERT_EQ(test::run_command(make_certs() + " " + other + " --process head").exit_code, 0);
  // No identity for the process.
  auto r = test::run_command(test::fovea_cli() + " run " + tracking_graph() +
                             " --process vision --domain 111 --for 5 --arg security=" + certs);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("no identity 'vision' in '" + certs + "'"), std::string::npos)
      << r.output;
  // A certificate another CA signed.
  std::filesystem::copy_file(other + "/head/cert.pem", certs + "/head/cert.pem",
                             std::filesystem::copy_options::overwrite_existing);
  r = test::run_command(test::fovea_cli() + " run " + tracking_graph() +
                        " --process head --domain 111 --for 5 --arg security=" + certs);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("the certificate '" + certs +
                          "/head/cert.pem' is not signed by the identity CA"),
            std::string::npos)
      << r.output;
  // A folder that is not there: the graph's <dds> line is named.
  r = test::run_command(test::fovea_cli() + " run " + tracking_graph() +
                        " --process head --domain 111 --for 5 --arg security=" + dir.path() +
                        "/none");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("sim_tracking.xml:"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("security folder '" + dir.path() + "/none' does not exist"),
            std::string::npos)
      << r.output;
}

TEST(Security, ParticipantsWithoutValidCredentialsNeitherReadStereoNorMoveTheHead) {
  test::TempDir dir;
  const std::string certs = dir.path() + "/certs", foreign = dir.path() + "/foreign";
  auto made = test::run_command(make_certs() + " " + certs + " --graph " + tracking_graph() +
                                " --arg clock=lockstep");
  ASSERT_EQ(made.exit_code, 0) << made.output;
  made = test::run_command(make_certs() + " " + foreign + " --process intruder");
  ASSERT_EQ(made.exit_code, 0) << made.output;

  const std::string report = dir.path() + "/vision.json";
  // Lockstep: the head renders the next frame once the vision side answered, so the loop's figures
  // do not depend on how busy the machine is, and sinusoid.xml's 10 s last as long as the secured
  // loop takes (about 30 s here), long enough for the intruders.
  FoveaProcess head({"run", tracking_graph(), "--process", "head", "--domain", "110", "--for",
                     "120", "--arg", "clock=lockstep", "--arg", "security=" + certs});
  FoveaProcess vision({"run", tracking_graph(), "--process", "vision", "--domain", "110", "--for",
                       "120", "--arg", "clock=lockstep", "--arg", "security=" + certs, "--report",
                       report});

  observe::Observer monitor(
      {.domain = 110, .name = "fovea/security-test/monitor", .profiles_file = "", .discovery_server = ""},
      observe::ObserverSecurity(certs));
  HeadWatch by_monitor(monitor);
  ASSERT_TRUE(wait_for(
      [&] { return by_monitor.stereo.load() >= 10 && by_monitor.joint_states.load() >= 10; }, 30s))
      << "the secured monitor saw " << by_monitor.stereo.load() << " stereo pairs and "
      << by_monitor.joint_states.load() << " joint states";
  // The graph's own identities are let in where the others will not be: the operator's command
  // writer matches the head's reader (vergence's and the tracker's too). Checked while the head
  // surely runs: a lockstep run of sinusoid.xml may end before the intruders are done.
  observe::Observer operator_({.domain = 110,
                               .name = "fovea/security-test/operator",
                               .profiles_file = "",
                               .discovery_server = ""},
                              observe::ObserverSecurity(certs, "operator"));
  auto allowed = operator_.advertise("fovea/head/joint_command", "fovea::msg::JointCommand");
  EXPECT_TRUE(wait_for([&] { return allowed->matched_readers() > 0; }, 15s));
  // Each identity may do what its permissions grant, nothing more: the monitor reads and cannot
  // command the head; the vision process's identity cannot write the head's joint states or images.
  EXPECT_THROW(monitor.advertise("fovea/head/joint_command", "fovea::msg::JointCommand"),
               std::runtime_error);
  {
    observe::Observer as_vision({.domain = 110,
                                 .name = "fovea/security-test/as-vision",
                                 .profiles_file = "",
                                 .discovery_server = ""},
                                observe::ObserverSecurity(certs, "vision"));
    EXPECT_THROW(as_vision.advertise("fovea/head/joint_state", "fovea::msg::JointState"),
                 std::runtime_error);
    EXPECT_THROW(as_vision.advertise("fovea/head/stereo", "fovea::msg::StereoImage"),
                 std::runtime_error);
    EXPECT_NO_THROW(as_vision.advertise("fovea/head/joint_command", "fovea::msg::JointCommand"));
  }

  observe::Observer plain(
      {.domain = 110, .name = "fovea/security-test/plain", .profiles_file = "", .discovery_server = ""});
  observe::Observer intruder(
      {.domain = 110, .name = "fovea/security-test/intruder", .profiles_file = "", .discovery_server = ""},
      observe::ObserverSecurity(foreign, "intruder"));
  HeadWatch by_plain(plain), by_intruder(intruder);
  auto plain_writer = plain.advertise("fovea/head/joint_command", "fovea::msg::JointCommand");
  auto intruder_writer = intruder.advertise("fovea/head/joint_command", "fovea::msg::JointCommand");

  by_monitor.reset_pan();
  const int stereo_before = by_monitor.stereo.load();
  const auto command = pan_command(40.0);
  std::thread t([&] { hammer(*intruder_writer, command, 6s); });
  hammer(*plain_writer, command, 6s);
  t.join();
  const int stereo_during = by_monitor.stereo.load() - stereo_before;

  // Neither found the graph: no stereo pair, no joint state, no reader for its commands, no topic.
  EXPECT_EQ(by_plain.stereo.load(), 0);
  EXPECT_EQ(by_plain.joint_states.load(), 0);
  EXPECT_EQ(by_intruder.stereo.load(), 0);
  EXPECT_EQ(by_intruder.joint_states.load(), 0);
  EXPECT_EQ(plain_writer->matched_readers(), 0u);
  EXPECT_EQ(intruder_writer->matched_readers(), 0u);
  for (const auto& t : plain.topics())
    EXPECT_TRUE(t.writers.empty() || t.name.rfind("fovea/", 0) != 0) << t.name;
  // The head stayed where the loop keeps it (the target moves +-10 deg), far from 40 deg; and the
  // loop kept running meanwhile.
  EXPECT_LT(by_monitor.max_abs_pan(), 25.0);
  EXPECT_GE(stereo_during, 20);

  // The loop tracked: the head ends with its scenario, then the vision side's evaluator reports.
  // Measured: secured alone 0.21 deg RMS, 100 % in the fovea, as plain; in this test, beside the
  // intruders and the monitor on a busy machine, 1.11 deg and 96 % once (the patch tracker pairs
  // each image with the joint state of its stamp, and one arrived unpaired).
  EXPECT_EQ(head.wait(90s), 0);
  vision.stop();
  std::ifstream in(report);
  ASSERT_TRUE(in.good()) << "no report " << report;
  const auto metrics = nlohmann::json::parse(in)["metrics"];
  EXPECT_GE(metrics["evaluated_frames"].get<double>(), 250) << metrics.dump(2);
  EXPECT_LE(metrics["gaze_error_deg_rms_tracking"].get<double>(), 2.0) << metrics.dump(2);
  EXPECT_GE(metrics["target_in_fovea_fraction_tracking"].get<double>(), 0.9) << metrics.dump(2);
}

}  // namespace
}  // namespace fovea
