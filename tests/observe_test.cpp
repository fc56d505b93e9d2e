// The observation API (fovea/observe.hpp) against real fovea graphs in other OS processes, through
// real DDS: discovery with host, process and component; raw readers of a graph's loaned images
// and keyed status; a raw writer that feeds a graph's typed reader. Domains 200-204.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <fstream>
#include <functional>
#include <mutex>
#include <thread>

#include <fastcdr/Cdr.h>
#include <fastcdr/FastBuffer.h>
#include <fastcdr/exceptions/Exception.h>

#include <random>

#include "fovea/msg/cdr.hpp"
#include "fovea/msg/type_support.hpp"
#include "fovea/observe.hpp"
#include "plugins/pattern.hpp"
#include "test_util.hpp"

namespace fovea {
namespace {

using namespace std::chrono_literals;

// `fovea` with arguments, in its own process; stopped with SIGINT when the object goes.
class FoveaProcess {
 public:
  explicit FoveaProcess(std::vector<std::string> args) {
    args.insert(args.begin(), test::fovea_cli());
    pid_ = fork();
    if (pid_ == 0) {
      std::vector<char*> argv;
      for (auto& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      execv(argv[0], argv.data());
      _exit(127);
    }
  }
  ~FoveaProcess() { stop(); }
  /// Exit code once the process ended by itself within `timeout`, or -1.
  int wait(std::chrono::seconds timeout) {
    const auto until = std::chrono::steady_clock::now() + timeout;
    while (pid_ > 0 && std::chrono::steady_clock::now() < until) {
      int status = 0;
      if (waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
      }
      std::this_thread::sleep_for(50ms);
    }
    return -1;
  }
  void stop() {
    if (pid_ <= 0) return;
    kill(pid_, SIGINT);
    if (wait(20s) < 0 && pid_ > 0) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
    pid_ = -1;
  }

 private:
  pid_t pid_ = -1;
};

bool wait_for(const std::function<bool()>& condition, std::chrono::seconds timeout = 30s) {
  const auto until = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < until) {
    if (condition()) return true;
    std::this_thread::sleep_for(20ms);
  }
  return condition();
}

std::string pipeline_graph() { return test::graphs_dir() + "/pipeline.xml"; }

std::optional<observe::TopicInfo> find_topic(const observe::Observer& o, const std::string& name) {
  for (auto& t : o.topics()) {
    if (t.name == name) return t;
  }
  return std::nullopt;
}

TEST(Observe, DiscoveryNamesTypeProcessHostAndComponentOfAGraphsPorts) {
  FoveaProcess cam({"run", pipeline_graph(), "--process", "cam", "--domain", "200", "--for", "60"});
  observe::Observer observer({.domain = 200, .name = "fovea/observe-test", .profiles_file = ""});
  std::atomic<int> callbacks{0};
  observer.on_topic([&](const observe::TopicInfo& t) {
    if (t.name == "fovea/test/stereo") callbacks.fetch_add(1);
  });
  ASSERT_TRUE(wait_for([&] {
    auto t = find_topic(observer, "fovea/test/stereo");
    return t && !t->writers.empty() && !t->writers[0].host.empty();
  }));
  const auto t = *find_topic(observer, "fovea/test/stereo");
  EXPECT_EQ(t.type, "fovea::msg::StereoImage");
  ASSERT_EQ(t.writers.size(), 1u);
  EXPECT_TRUE(t.readers.empty());
  char host[256] = {};
  gethostname(host, sizeof host - 1);
  EXPECT_EQ(t.writers[0].host, host);
  EXPECT_EQ(t.writers[0].process, "fovea/pipeline/cam");
  EXPECT_EQ(t.writers[0].component, "camera");
  EXPECT_TRUE(t.writers[0].reliable);  // fovea's writers offer reliability
  EXPECT_GE(callbacks.load(), 1);
  // The type as the writer announced it (its complete TypeObject) is fovea's own.
  ASSERT_TRUE(t.description) << "no TypeObject announced for " << t.type;
  EXPECT_EQ(t.description->name(), t.type);
  EXPECT_EQ(t.description->idl(), observe::describe_fovea_type(t.type)->idl());
  // The graph's status writer is seen too; the observer's own endpoints are not.
  ASSERT_TRUE(wait_for([&] { return find_topic(observer, "fovea/status").has_value(); }));
  auto reader = observer.subscribe("fovea/test/stereo", t.type, {}, [](const observe::Sample&) {});
  std::this_thread::sleep_for(500ms);
  EXPECT_TRUE(find_topic(observer, "fovea/test/stereo")->readers.empty());
}

TEST(Observe, RawReaderReceivesTheLoanedImagesOfAGraphWhole) {
  FoveaProcess cam({"run", pipeline_graph(), "--process", "cam", "--domain", "201", "--for", "60"});
  observe::Observer observer({.domain = 201, .name = "fovea/observe-test", .profiles_file = ""});
  std::mutex mutex;
  std::vector<std::vector<std::uint8_t>> samples;
  std::vector<observe::Sample> metas;
  auto reader = observer.subscribe("fovea/test/stereo", "fovea::msg::StereoImage", {.reliable = false, .depth = 2},
                                   [&](const observe::Sample& s) {
                                     std::lock_guard lock(mutex);
                                     if (samples.size() < 10) {
                                       samples.emplace_back(s.cdr.begin(), s.cdr.end());
                                       metas.push_back(s);
                                     }
                                   });
  ASSERT_TRUE(wait_for([&] {
    std::lock_guard lock(mutex);
    return samples.size() >= 10;
  }));
  std::lock_guard lock(mutex);
  auto image = std::make_unique<msg::StereoImage>();
  for (std::size_t i = 0; i < samples.size(); ++i) {
    ASSERT_GE(samples[i].size(), 4u);
    EXPECT_EQ(samples[i][1], 1) << "little-endian CDR expected";
    ASSERT_TRUE((msg::from_cdr(samples[i], *image)));
    EXPECT_EQ(image->width(), 640u);
    EXPECT_TRUE(test::check_pattern(*image, image->hdr().seq())) << "sample " << i << " is not whole";
    EXPECT_GT(metas[i].source_ns, 0);
    EXPECT_GE(metas[i].received_ns, metas[i].source_ns - 1'000'000'000);
    if (i > 0) {
      EXPECT_GT(metas[i].sequence, metas[i - 1].sequence);
    }
  }
  EXPECT_GE(reader->received(), 10u);
}

TEST(Observe, RawReaderOfAKeyedTransientLocalTopicGetsEveryComponentsStatus) {
  FoveaProcess graph({"run", pipeline_graph(), "--domain", "202", "--for", "60"});
  observe::Observer observer({.domain = 202, .name = "fovea/observe-test", .profiles_file = ""});
  std::mutex mutex;
  std::set<std::string> components;
  ASSERT_TRUE(wait_for([&] { return find_topic(observer, "fovea/status").has_value(); }));
  auto reader = observer.subscribe("fovea/status", "fovea::msg::ComponentStatus", {.reliable = true, .depth = 1},
                                   [&](const observe::Sample& s) {
                                     msg::ComponentStatus status;
                                     if (!msg::from_cdr(s.cdr, status)) return;
                                     std::lock_guard lock(mutex);
                                     components.insert(status.component_name().data());
                                   });
  // Two instances (camera and sink) through one keep-last-1 reader: one per key.
  ASSERT_TRUE(wait_for([&] {
    std::lock_guard lock(mutex);
    return components.size() >= 2;
  }));
  std::lock_guard lock(mutex);
  EXPECT_EQ(components, (std::set<std::string>{"camera", "sink"}));
}

TEST(Observe, RawWriterFeedsTheTypedReaderOfAGraph) {
  test::TempDir dir;
  const std::string report = dir.path() + "/sink.json";
  FoveaProcess sink({"run", pipeline_graph(), "--process", "sink", "--domain", "203", "--for", "12", "--report",
                     report});
  observe::Observer observer({.domain = 203, .name = "fovea/replay-test", .profiles_file = ""});
  auto writer = observer.advertise("fovea/test/stereo", "fovea::msg::StereoImage",
                                   observe::describe_fovea_type("fovea::msg::StereoImage"));
  ASSERT_TRUE(wait_for([&] {
    auto t = find_topic(observer, "fovea/test/stereo");
    return t && !t->readers.empty();
  })) << "the graph's reader is not discovered";
  ASSERT_TRUE(wait_for([&] { return writer->matched_readers() >= 1; }));
  std::this_thread::sleep_for(300ms);  // the reader's side of the match
  auto image = std::make_unique<msg::StereoImage>();
  constexpr int kFrames = 40;
  for (int i = 0; i < kFrames; ++i) {
    image->hdr().seq(static_cast<std::uint64_t>(i));
    image->hdr().stamp_ns(i * 33'000'000LL);
    test::fill_pattern(*image, static_cast<std::uint64_t>(i), 640, 480);
    const auto bytes = msg::to_cdr(*image);
    ASSERT_TRUE(writer->write(bytes, 1'000'000'000LL + i * 33'000'000LL));
    std::this_thread::sleep_for(33ms);
  }
  ASSERT_EQ(sink.wait(40s), 0);
  std::ifstream in(report);
  ASSERT_TRUE(in.good()) << report;
  const auto r = nlohmann::json::parse(in);
  const auto& metrics = r["metrics"];
  // A best-effort reader on one host: every frame expected, a few tolerated on 2 busy cores.
  EXPECT_GE(metrics["sink_frames"].get<double>(), kFrames - 5) << r.dump();
  EXPECT_EQ(metrics["sink_bad_pattern"].get<double>(), 0) << r.dump();
  EXPECT_EQ(metrics["sink_corrupt"].get<double>(), 0) << r.dump();
}

TEST(Observe, ARawWriterRefusesASampleWithoutItsHeaderOrTooLargeForItsType) {
  observe::Observer observer({.domain = 204, .name = "fovea/observe-test", .profiles_file = ""});
  auto writer = observer.advertise("fovea/test/joint", "fovea::msg::JointCommand",
                                   observe::describe_fovea_type("fovea::msg::JointCommand"));
  const std::vector<std::uint8_t> tiny = {0, 1};
  EXPECT_FALSE(writer->write(tiny, 0));
  std::vector<std::uint8_t> huge(1 << 20, 0);
  huge[1] = 1;
  EXPECT_FALSE(writer->write(huge, 0));
  msg::JointCommand command;
  EXPECT_TRUE(writer->write(msg::to_cdr(command), 0));
}

}  // namespace
}  // namespace fovea
