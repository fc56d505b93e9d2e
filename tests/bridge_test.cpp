// fovea bridge end to end: a real graph (sim_tracking's head process: sim_head on real DDS),
// `fovea bridge` on its domain, and Foxglove's own client (node, @foxglove/ws-protocol) decoding
// what it receives with Foxglove's OMG IDL deserialiser and the schemas the bridge advertised.
// Two clients at once, one of them stalled; the other keeps receiving at rate.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>

#include "test_util.hpp"

namespace fovea {
namespace {

using nlohmann::json;

// A TCP port free right now on the loopback interface.
int free_port() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = 0;
  bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a);
  socklen_t len = sizeof a;
  getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
  close(fd);
  return ntohs(a.sin_port);
}

using test::read_file;

json last_json_line(const std::string& text) {
  std::istringstream in(text);
  std::string line, last;
  while (std::getline(in, line)) {
    if (!line.empty()) last = line;
  }
  return json::parse(last, nullptr, false);
}

const json* channel_of(const json& client, const std::string& topic) {
  for (const auto& [id, c] : client["channels"].items()) {
    if (c["topic"] == topic) return &c;
  }
  return nullptr;
}

bool has_status(const json& client, const std::string& text) {
  for (const auto& s : client["statuses"]) {
    if (s["message"].get<std::string>().find(text) != std::string::npos) return true;
  }
  return false;
}

// One session: the graph's head process and the bridge in the background, the node clients
// together; then the graph stops first (the bridge must unadvertise its topics), then the bridge
// (SIGTERM: background jobs of a script ignore SIGINT).
struct Session {
  test::CommandResult result;
  std::string bridge_log, context;
  std::vector<json> clients;  // each client process's first report
};

Session run_session(int domain, const std::string& bridge_args,
                    const std::vector<std::string>& client_args) {
  test::TempDir dir;
  const std::string d = dir.path();
  const int port = free_port();
  const std::string node =
      "/usr/bin/node " + std::string(FOVEA_SOURCE_DIR) +
      "/tests/node/foxglove_bridge_client.js --url ws://127.0.0.1:" + std::to_string(port);
  std::string script = test::fovea_cli() + " run " + FOVEA_SOURCE_DIR +
                       "/config/sim_tracking.xml --process head" + " --domain " +
                       std::to_string(domain) + " --for 120 > " + d + "/graph.log 2>&1 & g=$!\n" +
                       test::fovea_cli() + " bridge --host 127.0.0.1 --port " +
                       std::to_string(port) + " --domain " + std::to_string(domain) +
                       " --for 120 " + bridge_args + " > " + d + "/bridge.log 2>&1 & b=$!\n";
  for (std::size_t i = 0; i < client_args.size(); ++i) {
    script += node + " " + client_args[i] + " > " + d + "/client" + std::to_string(i) +
              ".json & c" + std::to_string(i) + "=$!\n";
  }
  for (std::size_t i = 0; i < client_args.size(); ++i) {
    script += "wait $c" + std::to_string(i) + "; echo client" + std::to_string(i) + "=$?\n";
  }
  script +=
      "kill -TERM $g; wait $g; echo graph=$?\n"
      "for i in $(seq 100); do grep -q \"unadvertised fovea/head/stereo\" " +
      d + "/bridge.log && break; sleep 0.1; done\n" + "kill -TERM $b; wait $b; echo bridge=$?\n";
  Session s;
  s.result = test::run_command("bash " + dir.write("run.sh", script));
  s.bridge_log = read_file(d + "/bridge.log");
  s.context = s.result.output + "\n--- bridge.log\n" + s.bridge_log + "\n--- graph.log\n" +
              read_file(d + "/graph.log");
  for (std::size_t i = 0; i < client_args.size(); ++i) {
    const std::string out = read_file(d + "/client" + std::to_string(i) + ".json");
    const json report = last_json_line(out);
    EXPECT_NE(s.result.output.find("client" + std::to_string(i) + "=0"), std::string::npos)
        << out << s.context;
    s.clients.push_back(report.contains("clients") ? report["clients"][0] : json());
  }
  EXPECT_NE(s.result.output.find("bridge=0"), std::string::npos) << s.context;
  const auto summary = s.bridge_log.rfind("fovea bridge: ");
  if (summary != std::string::npos) std::cout << s.bridge_log.substr(summary);
  return s;
}

TEST(Bridge, AGraphSeenLiveByFoxglovesClientWithAStalledClientBeside) {
  const std::string stereo = "fovea/head/stereo", joints = "fovea/head/joint_state";
  const std::string topics = stereo + "," + joints + "," + stereo + "/left," + stereo + "/right";
  const std::string wait =
      "--wait-topics " + topics + " --wait-seconds 40 --topics " + topics + " --seconds 5";
  const Session session = run_session(221, "", {wait, wait + " --stall-after 5 --drain-seconds 2"});
  const std::string& context = session.context;
  const std::string& bridge_log = session.bridge_log;
  ASSERT_EQ(session.clients.size(), 2u);
  const json& f = session.clients[0];
  const json& s = session.clients[1];
  ASSERT_TRUE(f.is_object() && s.is_object()) << context;
  ASSERT_EQ(f["missingTopics"], json::array()) << f << context;

  // Every topic of the domain is advertised with a schema Foxglove's parser reads.
  for (const auto& [id, c] : f["channels"].items()) {
    EXPECT_EQ(c["encoding"], "cdr") << c;
    EXPECT_EQ(c["schemaEncoding"], "omgidl") << c;
    EXPECT_FALSE(c.contains("schemaError")) << c;
  }
  ASSERT_NE(channel_of(f, stereo), nullptr);
  EXPECT_EQ((*channel_of(f, stereo))["schemaName"], "fovea::msg::StereoImage");
  EXPECT_EQ((*channel_of(f, joints))["schemaName"], "fovea::msg::JointState");
  EXPECT_EQ((*channel_of(f, stereo + "/left"))["schemaName"], "foxglove::RawImage");
  EXPECT_EQ((*channel_of(f, stereo + "/right"))["schemaName"], "foxglove::RawImage");
  EXPECT_NE(channel_of(f, "fovea/sim/ground_truth"), nullptr);

  // Messages decode by their advertised schemas to plausible values.
  const json& rs = f["received"][stereo];
  const json& rj = f["received"][joints];
  const json& rl = f["received"][stereo + "/left"];
  const json& rr = f["received"][stereo + "/right"];
  std::cout << "reading client, 5 s: stereo " << rs["count"] << " (" << rs["rateHz"]
            << " Hz), joint_state " << rj["count"] << " (" << rj["rateHz"] << " Hz), left "
            << rl["count"] << ", right " << rr["count"] << "; stalled client: stereo "
            << s["received"][stereo]["count"] << "\n";
  for (const json* m : {&rs, &rj, &rl, &rr}) EXPECT_EQ((*m)["decodeErrors"], 0) << *m;
  EXPECT_EQ(rs["last"]["width"], 640);
  EXPECT_EQ(rs["last"]["height"], 480);
  EXPECT_EQ(rs["last"]["left"]["length"], 921600);
  EXPECT_GT(rs["last"]["left"]["mean"].get<double>(), 5.0) << "the camera sees a lit scene";
  // char[32] arrives as Foxglove decodes IDL chars: numbers.
  EXPECT_EQ(rs["last"]["hdr"]["frame_id"][0], 'h');
  EXPECT_EQ(rs["last"]["hdr"]["frame_id"][3], 'd');
  EXPECT_EQ(rs["last"]["hdr"]["frame_id"][4], 0);
  for (const json* eye : {&rl, &rr}) {
    EXPECT_EQ((*eye)["last"]["width"], 640);
    EXPECT_EQ((*eye)["last"]["height"], 480);
    EXPECT_EQ((*eye)["last"]["encoding"], "bgr8");
    EXPECT_EQ((*eye)["last"]["step"], 1920);
    EXPECT_EQ((*eye)["last"]["data"]["length"], 921600);
  }
  EXPECT_EQ(rl["last"]["frame_id"], "head/left");
  EXPECT_TRUE(rj["last"]["enabled"].get<bool>());
  EXPECT_LT(std::abs(rj["last"]["pan_deg"].get<double>()), 90.0);
  EXPECT_GT(rj["last"]["hdr"]["stamp_ns"].get<double>(), 0.0);

  // While the other client is stalled this one keeps receiving: on 2 busy cores the sim camera
  // gives 12-30 pairs/s and the best-effort reader gets about half of them, so the floor is low;
  // what tells a stall from a busy machine is the bridge's own count of what it dropped per client.
  // (ASan: about 2.5 times slower.)
  EXPECT_GE(rs["count"].get<int>(), 5) << rs;
  EXPECT_GE(rl["count"].get<int>(), 5) << rl;
  EXPECT_GE(rj["count"].get<int>(), 10) << rj;
  std::vector<std::pair<long, long>> sent_dropped;  // per client, from the bridge's log
  const std::regex line(R"(disconnected \((\d+) messages sent, (\d+) dropped\))");
  for (std::sregex_iterator it(bridge_log.begin(), bridge_log.end(), line), end; it != end; ++it) {
    sent_dropped.emplace_back(std::stol((*it)[1]), std::stol((*it)[2]));
  }
  ASSERT_EQ(sent_dropped.size(), 2u) << bridge_log;
  std::sort(sent_dropped.begin(), sent_dropped.end(),
            [](auto a, auto b) { return a.second < b.second; });
  std::cout << "bridge: reading client " << sent_dropped[0].first << " sent, "
            << sent_dropped[0].second << " dropped; stalled client " << sent_dropped[1].first
            << " sent, " << sent_dropped[1].second << " dropped\n";
#if defined(__SANITIZE_ADDRESS__)
  // Under ASan the node client beside an ASan head and bridge on 2 cores does not keep up with the
  // raw eyes (3.7 MB a frame): a fresh clone's run dropped 228 of its 435 (52 %) against the stalled
  // client's 539 of 657 (82 %). The stall still shows in the shares.
  const auto share = [](const std::pair<long, long>& sd) {
    return static_cast<double>(sd.second) / static_cast<double>(std::max(1L, sd.first + sd.second));
  };
  EXPECT_LT(share(sent_dropped[0]), share(sent_dropped[1])) << bridge_log;
  EXPECT_GT(sent_dropped[0].first, sent_dropped[1].first) << bridge_log;
#else
  EXPECT_LE(sent_dropped[0].second, sent_dropped[0].first / 10) << bridge_log;
#endif
  EXPECT_GT(sent_dropped[1].second, 0) << bridge_log;
  // The stalled client fell behind, lost messages and was told so.
  EXPECT_LT(s["received"][stereo]["count"].get<int>(), rs["count"].get<int>()) << s["received"];
  EXPECT_TRUE(has_status(s, "messages dropped")) << s["statuses"] << context;

  // The bridge opened readers for the subscriptions, closed them when the clients left, and
  // unadvertised the graph's topics when the graph stopped.
  EXPECT_NE(bridge_log.find("opened a best-effort reader on " + stereo), std::string::npos)
      << bridge_log;
  EXPECT_NE(bridge_log.find("closed the reader of " + stereo), std::string::npos) << bridge_log;
  EXPECT_NE(bridge_log.find("unadvertised " + stereo), std::string::npos) << bridge_log;
}

TEST(Bridge, JpegEyesDecodeAsFoxglovesCompressedImage) {
  const std::string topics = "fovea/head/stereo/left,fovea/head/stereo/right";
  const Session session = run_session(
      222, "--images jpeg --jpeg-quality 80",
      {"--wait-topics " + topics + " --wait-seconds 40 --topics " + topics + " --seconds 3"});
  ASSERT_EQ(session.clients.size(), 1u);
  const json& c = session.clients[0];
  ASSERT_TRUE(c.is_object()) << session.context;
  ASSERT_EQ(c["missingTopics"], json::array()) << c << session.context;
  for (const std::string eye : {"left", "right"}) {
    const json* ch = channel_of(c, "fovea/head/stereo/" + eye);
    ASSERT_NE(ch, nullptr);
    EXPECT_EQ((*ch)["schemaName"], "foxglove::CompressedImage");
    const json& r = c["received"]["fovea/head/stereo/" + eye];
    EXPECT_GE(r["count"].get<int>(), 5) << r;  // 3 s of a 12-30 Hz camera, ASan included
    EXPECT_EQ(r["decodeErrors"], 0) << r;
    EXPECT_EQ(r["last"]["format"], "jpeg");
    EXPECT_EQ(r["last"]["frame_id"], "head/" + eye);
    const double bytes_per_frame = r["bytes"].get<double>() / r["count"].get<double>();
    std::cout << eye << " eye as JPEG (quality 80): " << bytes_per_frame << " bytes a frame, "
              << r["rateHz"] << " Hz\n";
    EXPECT_GT(bytes_per_frame, 1000.0);
    EXPECT_LT(bytes_per_frame, 640.0 * 480 * 3 / 4);
  }
}

TEST(Bridge, BadArgumentsAreRefusedBeforeAnythingStarts) {
  auto r = test::run_command(test::fovea_cli() + " bridge --images png --domain 223");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("--images"), std::string::npos) << r.output;
  r = test::run_command(test::fovea_cli() + " bridge --jpeg-quality 0 --domain 223");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("--jpeg-quality"), std::string::npos) << r.output;
  // A port already taken: one clear line and exit 1.
  const int port = free_port();
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  ASSERT_EQ(bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  ASSERT_EQ(listen(fd, 1), 0);
  r = test::run_command(test::fovea_cli() + " bridge --host 127.0.0.1 --port " +
                        std::to_string(port) + " --domain 223 --for 5");
  close(fd);
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("cannot listen on 127.0.0.1:" + std::to_string(port)), std::string::npos)
      << r.output;
}

}  // namespace
}  // namespace fovea
