// Issue 12 §6: several heads on one DDS domain, each graph instance in its own namespace
// (fovea run --namespace), also split into processes that find each other through a Fast DDS
// Discovery Server (fovea run --discovery-server). Every run is a real `fovea run` of
// config/sim_tracking.xml in lockstep: deterministic, so a head beside another must score exactly
// as it does alone; a sample crossing from one head to the other (a frame, a command, a clock tick)
// would change its run. Domains 130-134.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <iterator>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "test_util.hpp"

namespace fovea {
namespace {

// Two heads, each with its own target: a circling target and one that jumps. Their scenarios are
// the shipped ones cut to their first kScenarioS seconds (SetUpTestSuite), to keep the test short.
struct Head {
  std::string ns;
  std::string scenario;
  std::string seed;
};
constexpr const char* kScenarioS = "5";
std::string scenario_dir;  // the cut copies
const Head kHeadA{"head_a", "sinusoid.xml", "1"};
const Head kHeadB{"lab/head_b", "jumps.xml", "2"};

// The metrics a head is judged by (the evaluator's and the simulator's).
const char* const kMetrics[] = {"gaze_error_deg_rms",
                                "gaze_error_deg_max",
                                "gaze_error_deg_rms_tracking",
                                "target_in_fovea_fraction_tracking",
                                "vergence_error_deg_rms",
                                "sim_frames",
                                "sim_frames_delivered",
                                "tracker_saccades",
                                "losses"};

// The shipped scenario with duration_s set to kScenarioS (textures are found by name, not path).
std::string cut_scenario(const std::string& name) {
  std::ifstream in(std::string(FOVEA_SOURCE_DIR) + "/hal/sim/scenarios/" + name);
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const auto at = text.find("duration_s=\"");
  EXPECT_NE(at, std::string::npos) << name << " has no duration_s";
  if (at != std::string::npos) {
    const auto end = text.find('"', at + 12);
    text.replace(at + 12, end - at - 12, kScenarioS);
  }
  const std::string path = scenario_dir + "/" + name;
  std::ofstream(path) << text;
  return path;
}

std::vector<std::string> run_args(const Head& head, int domain, const std::string& report,
                                  const std::string& ns, const std::string& process = "",
                                  const std::string& discovery_server = "") {
  std::vector<std::string> args{"run",
                                std::string(FOVEA_SOURCE_DIR) + "/config/sim_tracking.xml",
                                "--arg",
                                "clock=lockstep",
                                "--arg",
                                "scenario=" + scenario_dir + "/" + head.scenario,
                                "--arg",
                                "seed=" + head.seed,
                                "--domain",
                                std::to_string(domain),
                                "--report",
                                report};
  if (!ns.empty()) args.insert(args.end(), {"--namespace", ns});
  if (!process.empty()) args.insert(args.end(), {"--process", process});
  if (!discovery_server.empty()) args.insert(args.end(), {"--discovery-server", discovery_server});
  return args;
}

using test::read_json;

// Waits for every process to end by itself; false (with a failure) if one did not, or failed.
bool wait_all(std::vector<std::unique_ptr<test::FoveaProcess>>& processes) {
  bool ok = true;
  for (auto& p : processes) {
    const int code = p->wait(std::chrono::seconds(240));
    EXPECT_EQ(code, 0) << "a fovea run did not end cleanly";
    ok = ok && code == 0;
  }
  return ok;
}

// What the graph's metrics are, taken from the report (the head's process reports sim_*, the
// vision process the evaluator's).
nlohmann::json metrics_of(const std::vector<std::string>& reports) {
  nlohmann::json m = nlohmann::json::object();
  for (const auto& r : reports) {
    const auto j = read_json(r);
    EXPECT_TRUE(j.contains("metrics")) << r << " has no metrics";
    if (!j.contains("metrics")) continue;
    for (const auto& [k, v] : j["metrics"].items()) m[k] = v;
  }
  return m;
}

void expect_same_run(const nlohmann::json& alone, const nlohmann::json& together,
                     const std::string& what) {
  for (const char* key : kMetrics) {
    ASSERT_TRUE(alone.contains(key)) << key << " missing from the run alone";
    ASSERT_TRUE(together.contains(key)) << key << " missing from " << what;
    EXPECT_EQ(alone[key], together[key]) << what << ": " << key;
  }
  EXPECT_EQ(together["lockstep_timeouts"].get<double>(), 0) << what;
}

class Heads : public ::testing::Test {
 protected:
  // Each head alone on its own domain, without a namespace: the reference runs.
  static void SetUpTestSuite() {
    dir_ = new test::TempDir();
    scenario_dir = dir_->path();
    cut_scenario(kHeadA.scenario);
    cut_scenario(kHeadB.scenario);
    std::vector<std::unique_ptr<test::FoveaProcess>> runs;
    runs.push_back(std::make_unique<test::FoveaProcess>(run_args(kHeadA, 131, dir_->path() + "/a.json", "")));
    runs.push_back(std::make_unique<test::FoveaProcess>(run_args(kHeadB, 132, dir_->path() + "/b.json", "")));
    wait_all(runs);
    alone_a_ = new nlohmann::json(metrics_of({dir_->path() + "/a.json"}));
    alone_b_ = new nlohmann::json(metrics_of({dir_->path() + "/b.json"}));
    std::cout << "alone: A gaze rms " << (*alone_a_)["gaze_error_deg_rms"] << " deg, in fovea "
              << (*alone_a_)["target_in_fovea_fraction_tracking"] << "; B gaze rms "
              << (*alone_b_)["gaze_error_deg_rms"] << " deg, in fovea "
              << (*alone_b_)["target_in_fovea_fraction_tracking"] << "\n";
  }
  static void TearDownTestSuite() {
    delete alone_a_;
    delete alone_b_;
    delete dir_;
  }

  static test::TempDir* dir_;
  static nlohmann::json* alone_a_;
  static nlohmann::json* alone_b_;
};
test::TempDir* Heads::dir_ = nullptr;
nlohmann::json* Heads::alone_a_ = nullptr;
nlohmann::json* Heads::alone_b_ = nullptr;

// The references must be real tracking runs, or "equal" would say little.
TEST_F(Heads, EachHeadAloneTracksItsTarget) {
  for (const auto* m : {alone_a_, alone_b_}) {
    ASSERT_TRUE(m->contains("gaze_error_deg_rms_tracking"));
    EXPECT_LT((*m)["gaze_error_deg_rms_tracking"].get<double>(), 1.0);  // outside the jumps' transients
    EXPECT_GT((*m)["target_in_fovea_fraction_tracking"].get<double>(), 0.95);
    EXPECT_EQ((*m)["lockstep_timeouts"].get<double>(), 0);
  }
  // Different targets: their runs differ, so a head answering the other's frames would show.
  EXPECT_NE((*alone_a_)["gaze_error_deg_rms"], (*alone_b_)["gaze_error_deg_rms"]);
}

// Both heads on domain 130 at once, each graph (both its processes in one OS process) in its own
// namespace: every topic, the lockstep clock and fovea/status included, carries it.
TEST_F(Heads, TwoHeadsInTheirOwnNamespacesOnOneDomainScoreAsEachAlone) {
  test::TempDir out;
  std::vector<std::unique_ptr<test::FoveaProcess>> runs;
  runs.push_back(std::make_unique<test::FoveaProcess>(run_args(kHeadA, 130, out.path() + "/a.json", kHeadA.ns)));
  runs.push_back(std::make_unique<test::FoveaProcess>(run_args(kHeadB, 130, out.path() + "/b.json", kHeadB.ns)));
  ASSERT_TRUE(wait_all(runs));
  expect_same_run(*alone_a_, metrics_of({out.path() + "/a.json"}), "head A beside head B");
  expect_same_run(*alone_b_, metrics_of({out.path() + "/b.json"}), "head B beside head A");
  EXPECT_EQ(read_json(out.path() + "/a.json")["namespace"], kHeadA.ns);
  EXPECT_EQ(read_json(out.path() + "/b.json")["namespace"], kHeadB.ns);
}

// A process group of its own running `fastdds discovery` (a Python script that starts
// fast-discovery-server as its child): SIGINT to the group ends both.
class DiscoveryServer {
 public:
  explicit DiscoveryServer(int port) {
    pid_ = fork();
    if (pid_ == 0) {
      setpgid(0, 0);
      const std::string p = std::to_string(port);
      execlp("fastdds", "fastdds", "discovery", "-i", "0", "-l", "127.0.0.1", "-p", p.c_str(),
             static_cast<char*>(nullptr));
      _exit(127);
    }
    setpgid(pid_, pid_);
  }
  ~DiscoveryServer() {
    if (pid_ <= 0) return;
    kill(-pid_, SIGINT);
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(10);
    int status = 0;
    while (waitpid(pid_, &status, WNOHANG) == 0 && std::chrono::steady_clock::now() < until) {
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    kill(-pid_, SIGKILL);  // whatever is left of the group
    waitpid(pid_, &status, WNOHANG);
  }

 private:
  pid_t pid_ = -1;
};

// Both heads split into their two processes (head: the simulator; vision: everything else), four
// participants on domain 133 that are CLIENTs of a Discovery Server the test starts: no multicast
// discovery at all. Lockstep waits until every endpoint of each process is matched, so the runs are
// still those of each head alone in one process.
TEST_F(Heads, TwoHeadsSplitIntoProcessesFindEachOtherThroughADiscoveryServer) {
  if (test::run_command("command -v fastdds").exit_code != 0) {
    GTEST_SKIP() << "fastdds (Debian's fastdds-tools) is not installed: no Discovery Server to test with";
  }
  const int port = 21130;  // this test's own: the default 11811 may be a lab's server
  const std::string server = "127.0.0.1:" + std::to_string(port);
  DiscoveryServer discovery(port);
  test::TempDir out;
  std::vector<std::unique_ptr<test::FoveaProcess>> heads, visions;
  for (const auto* head : {&kHeadA, &kHeadB}) {
    const std::string base = out.path() + "/" + (head == &kHeadA ? "a" : "b");
    heads.push_back(std::make_unique<test::FoveaProcess>(
        run_args(*head, 133, base + "_head.json", head->ns, "head", server)));
    visions.push_back(std::make_unique<test::FoveaProcess>(
        run_args(*head, 133, base + "_vision.json", head->ns, "vision", server)));
  }
  // The simulator's process ends with its scenario; a vision process runs until it is stopped
  // (SIGINT: it shuts down in order and writes its report).
  ASSERT_TRUE(wait_all(heads));
  for (auto& v : visions) v->stop();
  for (const auto* head : {&kHeadA, &kHeadB}) {
    const std::string base = out.path() + "/" + (head == &kHeadA ? "a" : "b");
    const auto head_report = read_json(base + "_head.json");
    const auto vision_report = read_json(base + "_vision.json");
    EXPECT_EQ(head_report["discovery_server"], server);
    for (const auto* r : {&head_report, &vision_report}) {
      ASSERT_TRUE(r->contains("discovery_s"));
      ASSERT_FALSE((*r)["discovery_s"].is_null()) << "not every endpoint matched: " << r->dump();
      std::cout << head->ns << " " << (*r)["process"] << ": every endpoint matched "
                << (*r)["discovery_s"] << " s after the participant was created\n";
    }
    expect_same_run(head == &kHeadA ? *alone_a_ : *alone_b_,
                    metrics_of({base + "_head.json", base + "_vision.json"}),
                    head->ns + " in two processes through the Discovery Server");
  }
}

// Bad input is refused before anything starts, naming what would be valid.
TEST_F(Heads, BadNamespacesAndDiscoveryServersAreRefused) {
  const std::string graph = std::string(FOVEA_SOURCE_DIR) + "/config/sim_tracking.xml";
  auto r = test::run_command(test::fovea_cli() + " run " + graph + " --domain 134 --namespace 2nd/head");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("--namespace '2nd/head': segment '2nd' starts with a digit; valid: segments of "
                          "letters, digits and '_'"),
            std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("nothing was started"), std::string::npos) << r.output;
  r = test::run_command(test::fovea_cli() + " run " + graph + " --domain 134 --namespace 'head a/'");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("--namespace 'head a/' contains ' '"), std::string::npos) << r.output;

  r = test::run_command(test::fovea_cli() + " run " + graph + " --domain 134 --discovery-server 127.0.0.1");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("--discovery-server '127.0.0.1' has no port; expected IP:PORT[;IP:PORT...], e.g. "
                          "127.0.0.1:11811"),
            std::string::npos)
      << r.output;
  r = test::run_command(test::fovea_cli() + " topics --domain 134 --discovery-server 127.0.0.1:99999");
  EXPECT_NE(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("port '99999' is not a number in [1, 65535]"), std::string::npos) << r.output;
  r = test::run_command("FOVEA_DISCOVERY_SERVER=lab-server:11811 " + test::fovea_cli() + " topics --domain 134");
  EXPECT_NE(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("FOVEA_DISCOVERY_SERVER 'lab-server:11811': 'lab-server' is not an IPv4 address"),
            std::string::npos)
      << r.output;
}

}  // namespace
}  // namespace fovea
