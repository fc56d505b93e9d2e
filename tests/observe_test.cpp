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

using test::FoveaProcess;

using test::wait_for;

std::string pipeline_graph() { return test::graphs_dir() + "/pipeline.xml"; }

std::optional<observe::TopicInfo> find_topic(const observe::Observer& o, const std::string& name) {
  for (auto& t : o.topics()) {
    if (t.name == name) return t;
  }
  return std::nullopt;
}

TEST(Observe, DiscoveryNamesTypeProcessHostAndComponentOfAGraphsPorts) {
  FoveaProcess cam({"run", pipeline_graph(), "--process", "cam", "--domain", "200", "--for", "60"});
  std::atomic<int> callbacks{0}, late{0};  // outlive the observer that calls them
  observe::Observer observer(
      {.domain = 200, .name = "fovea/observe-test", .profiles_file = "", .discovery_server = ""});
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
  // A callback registered after discovery is told at once what discovery has seen.
  observer.on_topic([&](const observe::TopicInfo& seen) {
    if (seen.name == "fovea/test/stereo" && !seen.writers.empty()) late.fetch_add(1);
  });
  EXPECT_GE(late.load(), 1);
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
  observe::Observer observer({.domain = 201, .name = "fovea/observe-test", .profiles_file = "", .discovery_server = ""});
  std::mutex mutex;
  std::vector<std::vector<std::uint8_t>> samples;
  std::vector<observe::Sample> metas;
  auto reader = observer.subscribe("fovea/test/stereo", "fovea::msg::StereoImage",
                                   {.reliable = false, .depth = 2}, [&](const observe::Sample& s) {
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
    EXPECT_TRUE(test::check_pattern(*image, image->hdr().seq()))
        << "sample " << i << " is not whole";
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
  observe::Observer observer({.domain = 202, .name = "fovea/observe-test", .profiles_file = "", .discovery_server = ""});
  std::mutex mutex;
  std::set<std::string> components;
  ASSERT_TRUE(wait_for([&] { return find_topic(observer, "fovea/status").has_value(); }));
  auto reader = observer.subscribe("fovea/status", "fovea::msg::ComponentStatus",
                                   {.reliable = true, .depth = 1}, [&](const observe::Sample& s) {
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
  FoveaProcess sink({"run", pipeline_graph(), "--process", "sink", "--domain", "203", "--for", "12",
                     "--report", report});
  observe::Observer observer({.domain = 203, .name = "fovea/replay-test", .profiles_file = "", .discovery_server = ""});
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
  observe::Observer observer({.domain = 204, .name = "fovea/observe-test", .profiles_file = "", .discovery_server = ""});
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

TEST(Observe, ReadersAndWritersMayOutliveTheirObserver) {
  auto observer = std::make_unique<observe::Observer>(
      observe::ObserverOptions{.domain = 204, .name = "fovea/observe-test", .profiles_file = "", .discovery_server = ""});
  auto writer = observer->advertise("fovea/test/outlive", "fovea::msg::JointCommand");
  std::atomic<int> received{0};
  auto reader = observer->subscribe("fovea/test/outlive", "fovea::msg::JointCommand",
                                    {.reliable = true, .depth = 8},
                                    [&](const observe::Sample&) { received.fetch_add(1); });
  observer.reset();
  ASSERT_TRUE(wait_for([&] { return writer->matched_readers() >= 1; }));
  msg::JointCommand command;
  ASSERT_TRUE(wait_for([&] {
    writer->write(msg::to_cdr(command), 0);
    return received.load() > 0;
  }));
  reader.reset();
  writer.reset();
}

// ---------------------------------------------------------------------------------------------
// Types: every fovea message's description against Foxglove's own IDL parser and CDR reader.

// A sample of varied values, serialized by fovea's generated code: random bytes read by the
// generated deserializer (whose booleans must be 0 or 1: a type that refuses them gets bytes of
// 0 and 1 only), then written little- and big-endian.
template <class T>
std::array<std::vector<std::uint8_t>, 2> varied_sample(std::mt19937& rng) {
  namespace cdr = eprosima::fastcdr;
  auto value = std::make_unique<T>();
  for (int attempt = 0; attempt < 2; ++attempt) {
    std::vector<char> bytes(T::getMaxCdrSerializedSize());
    for (auto& b : bytes) b = static_cast<char>(attempt == 0 ? rng() : rng() & 1);
    cdr::FastBuffer in(bytes.data(), bytes.size());
    cdr::Cdr des(in, cdr::Cdr::LITTLE_ENDIANNESS, cdr::Cdr::DDS_CDR);
    try {
      value->deserialize(des);
      break;
    } catch (const cdr::exception::Exception&) {
    }
  }
  std::array<std::vector<std::uint8_t>, 2> out;
  for (int e = 0; e < 2; ++e) {
    std::vector<char> buf(T::getMaxCdrSerializedSize() + 8);
    cdr::FastBuffer fb(buf.data(), buf.size());
    cdr::Cdr ser(fb, e == 0 ? cdr::Cdr::LITTLE_ENDIANNESS : cdr::Cdr::BIG_ENDIANNESS,
                 cdr::Cdr::DDS_CDR);
    ser.serialize_encapsulation();
    value->serialize(ser);
    out[e].assign(buf.begin(),
                  buf.begin() + static_cast<std::ptrdiff_t>(ser.getSerializedDataLength()));
  }
  return out;
}

void write_file(const std::string& path, std::span<const std::uint8_t> bytes) {
  std::ofstream(path, std::ios::binary)
      .write(reinterpret_cast<const char*>(bytes.data()),
             static_cast<std::streamsize>(bytes.size()));
}

TEST(ObserveTypes, EveryFoveaMessageIdlAndJsonAgreeWithFoxglovesParserAndReader) {
  test::TempDir dir;
  std::mt19937 rng(11);
  std::map<std::string, std::array<std::vector<std::uint8_t>, 2>> samples;
#define FOVEA_MESSAGE(T) \
  samples[std::string(msg::MessageTraits<msg::T>::name)] = varied_sample<msg::T>(rng);
#include "fovea/msg/messages.def"
#undef FOVEA_MESSAGE
  ASSERT_EQ(samples.size(), msg::message_names().size());
  for (const auto& name : msg::message_names()) {
    SCOPED_TRACE(name);
    const auto d = observe::describe_fovea_type(name);
    ASSERT_TRUE(d);
    EXPECT_EQ(d->name(), name);
    const std::string idl = d->idl();
    EXPECT_EQ(idl.find("#include"), std::string::npos);
    const auto& [le, be] = samples[name];
    // Big arrays summarised past 1024 elements (the node script computes the same summaries).
    const auto json = d->to_json(le, 1024);
    EXPECT_EQ(json, d->to_json(be, 1024)) << "little and big endian decode differently";
    EXPECT_TRUE(json.contains(name == "fovea::msg::ClockTick" ? "now_ns" : "hdr"))
        << json.dump().substr(0, 200);
    std::ofstream(dir.path() + "/" + name + ".idl") << idl;
    std::ofstream(dir.path() + "/" + name + ".json") << json.dump();
    write_file(dir.path() + "/" + name + ".le.cdr", le);
    write_file(dir.path() + "/" + name + ".be.cdr", be);
  }
  const auto r = test::run_command(
      "NODE_PATH=" + std::string(FOVEA_SOURCE_DIR) + "/tests/node/node_modules /usr/bin/node " +
      std::string(FOVEA_SOURCE_DIR) + "/tests/node/check_types.js " + dir.path());
  EXPECT_EQ(r.exit_code, 0) << r.output << "\nThe IDL of " << msg::message_names().front() << ":\n"
                            << observe::describe_fovea_type(msg::message_names().front())->idl();
  EXPECT_NE(r.output.find("ok: " + std::to_string(msg::message_names().size()) + " types"),
            std::string::npos)
      << r.output;
}

TEST(ObserveTypes, BigArraysAreSummarisedAndCharArraysAreStrings) {
  const auto d = observe::describe_fovea_type("fovea::msg::StereoImage");
  ASSERT_TRUE(d);
  auto image = std::make_unique<msg::StereoImage>();
  test::fill_pattern(*image, 3, 640, 480);
  std::strcpy(image->hdr().frame_id().data(), "left");
  image->hdr().seq(3);
  const auto bytes = msg::to_cdr(*image);
  const auto json = d->to_json(bytes);
  EXPECT_EQ(json["hdr"]["frame_id"], "left");
  EXPECT_EQ(json["hdr"]["seq"], 3);
  EXPECT_EQ(json["width"], 640);
  EXPECT_EQ(json["left"]["size"], 921600);
  double sum = 0;
  for (auto b : image->left()) sum += b;
  EXPECT_DOUBLE_EQ(json["left"]["mean"].get<double>(), sum / 921600);
  // The IDL declares what StereoImage uses, its header first, in fovea's modules.
  const std::string idl = d->idl();
  EXPECT_LT(idl.find("struct Header"), idl.find("struct StereoImage"));
  EXPECT_NE(idl.find("octet left[921600];"), std::string::npos) << idl;
  EXPECT_NE(idl.find("char frame_id[32];"), std::string::npos) << idl;
  // Bytes that do not fit the type: an error naming the type and the field.
  try {
    d->to_json(std::span(bytes).first(100));
    FAIL() << "a truncated sample decoded";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("fovea::msg::StereoImage"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("left"), std::string::npos) << e.what();
  }
  std::vector<std::uint8_t> xcdr2 = bytes;
  xcdr2[1] = 0x07;
  EXPECT_THROW(d->to_json(xcdr2), std::runtime_error);
  EXPECT_FALSE(observe::describe_fovea_type("fovea::msg::NoSuchType"));
}

}  // namespace
}  // namespace fovea
