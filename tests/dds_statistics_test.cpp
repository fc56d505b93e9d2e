// Fast DDS statistics (issue 11 §4): `fovea run --dds-statistics on` (or <dds statistics="on"/> in
// the graph) makes every participant of the graph publish the statistics topics that eProsima's
// Fast DDS Monitor charts, with data in them; without it there are none. The test plays the
// monitor: a foreign Fast DDS participant that subscribes to the statistics topics with the
// statistics module's recommended reader QoS and decodes the samples by the layout of Fast DDS's
// own fastdds/statistics/types.idl (not with fovea's types, nor with the library's hidden ones).
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/domain/DomainParticipantListener.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/topic/TopicDataType.hpp>
#include <fastdds/statistics/dds/subscriber/qos/DataReaderQos.hpp>
#include <fastdds/statistics/topic_names.hpp>
#include <fastrtps/utils/md5.h>
#include <gtest/gtest.h>
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "fovea/graph.hpp"
#include "test_util.hpp"

extern char** environ;

namespace fovea {
namespace {

namespace fdds = eprosima::fastdds::dds;
namespace stats = eprosima::fastdds::statistics;
using eprosima::fastrtps::rtps::InstanceHandle_t;
using eprosima::fastrtps::rtps::SerializedPayload_t;
using eprosima::fastrtps::types::ReturnCode_t;

constexpr int kDomainOn = 230;
constexpr int kDomainOff = 231;
constexpr auto kTimeout = std::chrono::seconds(90);  // 2 busy cores, ASan: generous

// The statistics topics, with their type names and the size of their key (the key fields come
// first in every one of these structs, as octet arrays: GUIDs of 16 bytes).
struct StatisticsTopic {
  const char* topic;
  const char* type;
  std::size_t key_bytes;
};
const StatisticsTopic kHistoryLatency{stats::HISTORY_LATENCY_TOPIC,
                                      "eprosima::fastdds::statistics::WriterReaderData", 32};
const StatisticsTopic kPublicationThroughput{stats::PUBLICATION_THROUGHPUT_TOPIC,
                                             "eprosima::fastdds::statistics::EntityData", 16};
const StatisticsTopic kSubscriptionThroughput{stats::SUBSCRIPTION_THROUGHPUT_TOPIC,
                                              "eprosima::fastdds::statistics::EntityData", 16};
const StatisticsTopic kDiscovery{stats::DISCOVERY_TOPIC, "eprosima::fastdds::statistics::DiscoveryTime",
                                 32};
const StatisticsTopic kPhysicalData{stats::PHYSICAL_DATA_TOPIC,
                                    "eprosima::fastdds::statistics::PhysicalData", 16};

// Every topic the option turns on (dds.cpp lists them by alias).
const std::vector<std::string> kAllStatisticsTopics = {
    stats::HISTORY_LATENCY_TOPIC, stats::NETWORK_LATENCY_TOPIC, stats::PUBLICATION_THROUGHPUT_TOPIC,
    stats::SUBSCRIPTION_THROUGHPUT_TOPIC, stats::RTPS_SENT_TOPIC, stats::RTPS_LOST_TOPIC,
    stats::RESENT_DATAS_TOPIC, stats::HEARTBEAT_COUNT_TOPIC, stats::ACKNACK_COUNT_TOPIC,
    stats::NACKFRAG_COUNT_TOPIC, stats::GAP_COUNT_TOPIC, stats::DATA_COUNT_TOPIC,
    stats::PDP_PACKETS_TOPIC, stats::EDP_PACKETS_TOPIC, stats::DISCOVERY_TOPIC,
    stats::SAMPLE_DATAS_TOPIC, stats::PHYSICAL_DATA_TOPIC};

// A sample as it came off the wire: the CDR body after the 4-byte encapsulation header.
struct RawSample {
  std::vector<std::uint8_t> body;
  bool little_endian = true;
};

// A type that keeps each sample's serialized bytes; the test decodes them by types.idl's layout.
class RawType final : public fdds::TopicDataType {
 public:
  RawType(const std::string& name, std::size_t key_bytes) : key_bytes_(key_bytes) {
    setName(name.c_str());
    m_typeSize = 64 * 1024;
    m_isGetKeyDefined = true;  // keyed topics: the reader's topic kind must match the writer's
  }
  bool serialize(void*, SerializedPayload_t*) override { return false; }  // read only
  bool deserialize(SerializedPayload_t* payload, void* data) override {
    if (payload->length < 4) return false;
    auto* s = static_cast<RawSample*>(data);
    s->little_endian = payload->data[1] == 0x01;  // CDR_LE / PL_CDR_LE
    s->body.assign(payload->data + 4, payload->data + payload->length);
    return true;
  }
  std::function<std::uint32_t()> getSerializedSizeProvider(void*) override {
    return [] { return 0u; };
  }
  void* createData() override { return new RawSample; }
  void deleteData(void* data) override { delete static_cast<RawSample*>(data); }
  // The key hash as the RTPS specification defines it: the key fields big-endian (octets here),
  // MD5'd when longer than 16 bytes.
  bool getKey(void* data, InstanceHandle_t* handle, bool) override {
    const auto& body = static_cast<RawSample*>(data)->body;
    if (body.size() < key_bytes_) return false;
    std::memset(handle->value, 0, 16);
    if (key_bytes_ <= 16) {
      std::memcpy(handle->value, body.data(), key_bytes_);
    } else {
      MD5 md5;
      md5.init();
      md5.update(body.data(), static_cast<unsigned int>(key_bytes_));
      md5.finalize();
      std::memcpy(handle->value, md5.digest, 16);
    }
    return true;
  }

 private:
  std::size_t key_bytes_;
};

// Little-endian CDR reading of a sample body (offsets from the body's start, aligned as CDR does).
class CdrBody {
 public:
  explicit CdrBody(const RawSample& s) : s_(s) {}
  bool skip(std::size_t n) {
    pos_ += n;
    return pos_ <= s_.body.size();
  }
  template <class T>
  std::optional<T> read() {
    pos_ = (pos_ + sizeof(T) - 1) / sizeof(T) * sizeof(T);
    if (!s_.little_endian || pos_ + sizeof(T) > s_.body.size()) return std::nullopt;
    T v;
    std::memcpy(&v, s_.body.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  std::optional<std::string> read_string() {
    auto n = read<std::uint32_t>();
    if (!n || *n == 0 || pos_ + *n > s_.body.size()) return std::nullopt;
    std::string out(reinterpret_cast<const char*>(s_.body.data() + pos_), *n - 1);  // no NUL
    pos_ += *n;
    return out;
  }

 private:
  const RawSample& s_;
  std::size_t pos_ = 0;
};

// What the monitor has seen: writers discovered (topic names) and, per statistics topic read, the
// decoded samples as text for the failure messages plus whether one carried data.
class MonitorListener final : public fdds::DomainParticipantListener {
 public:
  void on_publisher_discovery(fdds::DomainParticipant*,
                              eprosima::fastrtps::rtps::WriterDiscoveryInfo&& info) override {
    if (info.status != eprosima::fastrtps::rtps::WriterDiscoveryInfo::DISCOVERED_WRITER) return;
    std::lock_guard lock(mutex_);
    writer_topics_.insert(info.info.topicName().to_string());
  }
  std::set<std::string> writer_topics() const {
    std::lock_guard lock(mutex_);
    return writer_topics_;
  }

 private:
  mutable std::mutex mutex_;
  std::set<std::string> writer_topics_;
};

class Monitor {
 public:
  explicit Monitor(int domain) {
    // Fast DDS also turns statistics writers on from FASTDDS_STATISTICS, in every participant of a
    // process that has it (measured: set, the "off" test fails, and this monitor would publish
    // statistics too). The graph's own switch is what is tested: neither this process nor the
    // fovea run it starts has the variable.
    unsetenv("FASTDDS_STATISTICS");
    auto* factory = fdds::DomainParticipantFactory::get_instance();
    fdds::DomainParticipantQos qos = factory->get_default_participant_qos();
    qos.name("dds_statistics_test monitor");
    participant_ = factory->create_participant(domain, qos, &listener_,
                                               fdds::StatusMask::none());
    if (participant_ != nullptr) {
      subscriber_ = participant_->create_subscriber(fdds::SUBSCRIBER_QOS_DEFAULT);
    }
  }
  ~Monitor() {
    if (participant_ == nullptr) return;
    participant_->delete_contained_entities();
    fdds::DomainParticipantFactory::get_instance()->delete_participant(participant_);
  }
  bool ok() const { return subscriber_ != nullptr; }

  fdds::DataReader* subscribe(const StatisticsTopic& t) {
    fdds::TypeSupport type(new RawType(t.type, t.key_bytes));
    if (type.register_type(participant_) != ReturnCode_t::RETCODE_OK) return nullptr;
    fdds::Topic* topic = participant_->find_topic(t.topic, {0, 0});
    if (topic == nullptr) topic = participant_->create_topic(t.topic, t.type, fdds::TOPIC_QOS_DEFAULT);
    if (topic == nullptr) return nullptr;
    // The statistics module's recommended reader QoS (reliable, transient local): samples
    // published before the monitor joined (discoveries at start-up) still arrive.
    return subscriber_->create_datareader(topic, stats::dds::STATISTICS_DATAREADER_QOS);
  }

  static std::vector<RawSample> take(fdds::DataReader* reader) {
    std::vector<RawSample> out;
    RawSample s;
    fdds::SampleInfo info;
    while (reader->take_next_sample(&s, &info) == ReturnCode_t::RETCODE_OK) {
      if (info.valid_data) out.push_back(s);
    }
    return out;
  }

  std::set<std::string> writer_topics() const { return listener_.writer_topics(); }

 private:
  MonitorListener listener_;
  fdds::DomainParticipant* participant_ = nullptr;
  fdds::Subscriber* subscriber_ = nullptr;
};

// `fovea run ...` in the background, its output in a file; stop() ends it as a user would (SIGTERM).
class FoveaRun {
 public:
  FoveaRun(const std::vector<std::string>& args, const std::string& log) : log_(log) {
    // The command itself (test::fovea_cli() is a shell prefix), with the test plug-ins on its path.
    std::vector<std::string> argv_s{std::string(FOVEA_BINARY_DIR) + "/bin/fovea"};
    argv_s.insert(argv_s.end(), args.begin(), args.end());
    std::vector<char*> argv;
    for (auto& a : argv_s) argv.push_back(a.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_adddup2(&actions, 1, 2);
    std::vector<std::string> env_s{"FOVEA_PLUGIN_PATH=" + test::test_plugin_dir()};
    for (char** e = environ; *e != nullptr; ++e) {
      if (std::strncmp(*e, "FOVEA_PLUGIN_PATH=", 18) != 0) env_s.emplace_back(*e);
    }
    std::vector<char*> envp;
    for (auto& e : env_s) envp.push_back(e.data());
    envp.push_back(nullptr);
    if (posix_spawn(&pid_, argv[0], &actions, nullptr, argv.data(), envp.data()) != 0) pid_ = -1;
    posix_spawn_file_actions_destroy(&actions);
  }
  ~FoveaRun() {
    if (pid_ > 0) stop();
  }
  bool started() const { return pid_ > 0; }
  pid_t pid() const { return pid_; }
  bool running() {
    if (pid_ <= 0) return false;
    int status = 0;
    const pid_t r = waitpid(pid_, &status, WNOHANG);
    if (r == pid_) {
      pid_ = -1;
      exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
      return false;
    }
    return true;
  }
  /// SIGTERM, then the exit code (SIGKILL and -1 after 30 s).
  int stop() {
    if (running()) {
      kill(pid_, SIGTERM);
      const auto t0 = std::chrono::steady_clock::now();
      while (running() && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(30)) {
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
      }
      if (running()) {
        kill(pid_, SIGKILL);
        waitpid(pid_, nullptr, 0);
        pid_ = -1;
        exit_code_ = -1;
      }
    }
    return exit_code_;
  }
  std::string output() const {
    std::ifstream in(log_);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  }

 private:
  std::string log_;
  pid_t pid_ = -1;
  int exit_code_ = -1;
};

std::vector<std::string> pipeline_run(int domain) {
  return {"run", test::graphs_dir() + "/pipeline.xml", "--domain", std::to_string(domain),
          "--for", "120"};
}

std::string hostname() {
  char name[256] = {};
  gethostname(name, sizeof(name) - 1);
  return name;
}

// One statistics topic read until a sample passes `check` (it returns a description of the data,
// or nothing when the sample is not the one awaited).
struct Awaited {
  using Check = std::function<std::optional<std::string>(const RawSample&)>;
  Awaited(const StatisticsTopic& t, Check c) : topic(t), check(std::move(c)) {}
  StatisticsTopic topic;
  Check check;
  fdds::DataReader* reader = nullptr;
  std::optional<std::string> found;
  int samples = 0;
};

// A float statistic in (0, max): latency (ns) or throughput (bytes/s) of a running stream.
Awaited::Check positive_float_after(std::size_t key_bytes,
                                                                                  float max,
                                                                                  const char* unit) {
  return [=](const RawSample& s) -> std::optional<std::string> {
    CdrBody in(s);
    if (!in.skip(key_bytes)) return std::nullopt;
    const auto v = in.read<float>();
    if (!v || !std::isfinite(*v) || *v <= 0 || *v >= max) return std::nullopt;
    return std::to_string(*v) + " " + unit;
  };
}

TEST(DdsStatistics, OnPublishesTheMonitorsTopicsWithData) {
  test::TempDir dir;
  Monitor monitor(kDomainOn);
  ASSERT_TRUE(monitor.ok());
  std::vector<Awaited> awaited;
  // The monitor's latency chart: write-to-notification latency of the camera -> sink stream.
  awaited.emplace_back(kHistoryLatency, positive_float_after(32, 10e9f, "ns"));
  // Its throughput charts, per writer and per reader.
  awaited.emplace_back(kPublicationThroughput, positive_float_after(16, 1e10f, "B/s"));
  awaited.emplace_back(kSubscriptionThroughput, positive_float_after(16, 1e10f, "B/s"));
  // The monitor's entity graph: discoveries, stamped.
  awaited.emplace_back(kDiscovery, [](const RawSample& s) -> std::optional<std::string> {
                       CdrBody in(s);
                       in.skip(32);
                       const auto t = in.read<std::uint64_t>();
                       if (!t || *t == 0) return std::nullopt;
                       return "discovery at " + std::to_string(*t) + " ns";
                     });
  // Where the participant runs: this host ("NAME:HOSTID") and the fovea process (its pid).
  const std::string host = hostname();
  pid_t fovea_pid = -1;
  awaited.emplace_back(kPhysicalData, [&host, &fovea_pid](const RawSample& s) -> std::optional<std::string> {
    CdrBody in(s);
    in.skip(16);
    const auto h = in.read_string();
    const auto user = in.read_string();
    const auto process = in.read_string();
    if (!h || !user || !process || h->substr(0, h->find(':')) != host ||
        *process != std::to_string(fovea_pid)) {
      return std::nullopt;
    }
    return "host " + *h + ", user " + *user + ", process " + *process;
  });
  for (auto& a : awaited) {
    a.reader = monitor.subscribe(a.topic);
    ASSERT_NE(a.reader, nullptr) << a.topic.topic;
  }

  auto args = pipeline_run(kDomainOn);
  args.insert(args.end(), {"--dds-statistics", "on"});
  FoveaRun run(args, dir.path() + "/fovea.log");
  ASSERT_TRUE(run.started());
  fovea_pid = run.pid();

  const auto t0 = std::chrono::steady_clock::now();
  auto all_found = [&] {
    for (const auto& a : awaited) {
      if (!a.found) return false;
    }
    const auto writers = monitor.writer_topics();
    for (const auto& t : kAllStatisticsTopics) {
      if (!writers.contains(t)) return false;
    }
    return true;
  };
  while (!all_found() && run.running() && std::chrono::steady_clock::now() - t0 < kTimeout) {
    for (auto& a : awaited) {
      for (const auto& s : Monitor::take(a.reader)) {
        ++a.samples;
        if (!a.found) a.found = a.check(s);
      }
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  const double waited_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_TRUE(run.running()) << "fovea run ended early:\n" << run.output();
  const auto writers = monitor.writer_topics();
  for (const auto& t : kAllStatisticsTopics) {
    EXPECT_TRUE(writers.contains(t)) << "no writer of " << t << " discovered in " << waited_s << " s";
  }
  for (const auto& a : awaited) {
    EXPECT_TRUE(a.found) << a.topic.topic << ": " << a.samples << " samples in " << waited_s
                         << " s, none with plausible data";
    if (a.found) std::cout << a.topic.topic << ": " << *a.found << " (" << a.samples << " samples)\n";
  }
  std::cout << "all statistics seen after " << waited_s << " s\n";
  EXPECT_EQ(run.stop(), 0) << run.output();
}

TEST(DdsStatistics, OffPublishesNoStatisticsTopic) {
  test::TempDir dir;
  Monitor monitor(kDomainOff);
  ASSERT_TRUE(monitor.ok());
  FoveaRun run(pipeline_run(kDomainOff), dir.path() + "/fovea.log");
  ASSERT_TRUE(run.started());
  // The graph's own writers are seen: discovery works, so the absence below means something.
  const auto t0 = std::chrono::steady_clock::now();
  auto has = [&](const std::string& topic) { return monitor.writer_topics().contains(topic); };
  while (!(has("fovea/test/stereo") && has("fovea/status")) && run.running() &&
         std::chrono::steady_clock::now() - t0 < kTimeout) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  ASSERT_TRUE(has("fovea/test/stereo") && has("fovea/status")) << run.output();
  // A participant announces its writers together; give late ones a few announcement periods.
  std::this_thread::sleep_for(std::chrono::seconds(3));
  for (const auto& t : monitor.writer_topics()) {
    EXPECT_NE(t.rfind("_fastdds_statistics_", 0), 0u) << "statistics writer without the option: " << t;
  }
  EXPECT_EQ(run.stop(), 0) << run.output();
}

TEST(DdsStatistics, GraphAttributeIsReadAndCheckedByName) {
  test::TempDir dir;
  const std::string graph_text = R"(<graph name="g">
  <dds statistics="%s"/>
  <process name="p">
    <component name="sink" plugin="test_image_sink">
      <input port="stereo" topic="fovea/test/stereo" external="true"/>
    </component>
  </process>
</graph>
)";
  auto graph_with = [&](const std::string& value) {
    std::string text = graph_text;
    text.replace(text.find("%s"), 2, value);
    return dir.write("g_" + value + ".xml", text);
  };
  for (const auto& [value, expected] : std::map<std::string, bool>{{"on", true}, {"off", false}}) {
    std::vector<Diagnostic> diagnostics;
    const GraphSpec g = read_graph(graph_with(value), {}, diagnostics);
    EXPECT_TRUE(diagnostics.empty()) << value;
    EXPECT_EQ(g.dds.statistics, expected) << value;
  }
  {
    std::vector<Diagnostic> diagnostics;
    const std::string file = dir.write("g_none.xml", "<graph name=\"g\"><dds/></graph>");
    EXPECT_FALSE(read_graph(file, {}, diagnostics).dds.statistics);
  }
  const std::string bad = graph_with("yes");
  const auto r = test::run_command(test::fovea_cli() + " check " + bad);
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find(bad + ":2: <dds> statistics = 'yes' is not one of: on, off"), std::string::npos)
      << r.output;
}

TEST(DdsStatistics, BadCommandLineValueNamesTheOptionAndTheValidValues) {
  const auto r = test::run_command(test::fovea_cli() + " run " + test::graphs_dir() +
                                   "/pipeline.xml --for 1 --dds-statistics yes");
  EXPECT_NE(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("--dds-statistics"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("yes"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("on"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("off"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("running graph"), std::string::npos) << "started anyway:\n" << r.output;
}

}  // namespace
}  // namespace fovea
