// The Foxglove WebSocket server against Foxglove's own client (@foxglove/ws-protocol with `ws`,
// run by Debian's node): channels listed, subscriptions served and decoded with Foxglove's OMG IDL
// deserialiser, client errors answered with status messages, a stalled client dropped behind
// without holding up the publisher or the other clients.
#include "foxglove/server.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <future>
#include <iostream>
#include <mutex>
#include <thread>

#include "foxglove/node_client.hpp"

namespace fovea::foxglove {
namespace {

using namespace std::chrono_literals;
using nlohmann::json;

constexpr const char* kCounterIdl = R"(module test {
struct Counter {
  uint32 count;
  sequence<uint8> padding;
};
};
)";

// test::Counter as little-endian CDR with its encapsulation header.
std::vector<std::uint8_t> counter_cdr(std::uint32_t count, std::size_t padding) {
  std::vector<std::uint8_t> b = {0x00, 0x01, 0x00, 0x00};
  auto u32 = [&](std::uint32_t v) {
    for (int i = 0; i < 4; ++i) b.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
  };
  u32(count);
  u32(static_cast<std::uint32_t>(padding));
  for (std::size_t i = 0; i < padding; ++i) b.push_back(static_cast<std::uint8_t>(i % 7));
  return b;
}

// Publishes a counter on one channel at a fixed rate until destroyed; counts its ticks.
class Publisher {
 public:
  Publisher(Server& server, ChannelId channel, double rate_hz, std::size_t padding)
      : thread_([=, this, &server] {
          const auto period = std::chrono::duration<double>(1.0 / rate_hz);
          auto next = std::chrono::steady_clock::now();
          std::uint32_t count = 0;
          while (!stop_) {
            const auto cdr = counter_cdr(++count, padding);
            server.publish(channel, static_cast<std::uint64_t>(count), cdr);
            ticks_ = count;
            next += std::chrono::duration_cast<std::chrono::steady_clock::duration>(period);
            std::this_thread::sleep_until(next);
          }
        }) {}
  ~Publisher() {
    stop_ = true;
    thread_.join();
  }
  std::uint32_t ticks() const { return ticks_; }

 private:
  std::atomic<bool> stop_{false};
  std::atomic<std::uint32_t> ticks_{0};
  std::thread thread_;
};

template <class Pred>
bool wait_for(Pred pred, std::chrono::seconds timeout = 20s) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (!pred()) {
    if (std::chrono::steady_clock::now() > deadline) return false;
    std::this_thread::sleep_for(20ms);
  }
  return true;
}

struct Events {
  std::mutex mutex;
  std::vector<std::pair<ChannelId, bool>> list;
  void add(ChannelId c, bool active) {
    std::lock_guard lock(mutex);
    list.emplace_back(c, active);
  }
  std::vector<std::pair<ChannelId, bool>> get() {
    std::lock_guard lock(mutex);
    return list;
  }
};

ChannelSpec counter_channel(const std::string& topic) {
  ChannelSpec spec;
  spec.topic = topic;
  spec.schema_name = "test::Counter";
  spec.schema = kCounterIdl;
  return spec;
}

// A server on a free port of the loopback interface that logs nowhere.
ServerOptions local_options() {
  ServerOptions o;
  o.host = "127.0.0.1";
  o.port = 0;
  o.log = [](const std::string&) {};
  return o;
}

std::string url(const Server& server) { return "ws://127.0.0.1:" + std::to_string(server.port()); }

bool has_status(const json& client, const std::string& text) {
  for (const auto& s : client["statuses"]) {
    if (s["message"].get<std::string>().find(text) != std::string::npos) return true;
  }
  return false;
}

TEST(FoxgloveServer, ManyClientsListSubscribeAndDecodeWithFoxglovesClient) {
  ServerOptions options = local_options();
  options.name = "fovea test";
  options.metadata = {{"domain", "220"}};
  Server server(options);
  Events events;
  server.set_subscription_handler([&](ChannelId c, bool active) { events.add(c, active); });
  const ChannelId counter = server.add_channel(counter_channel("test/counter"));
  const ChannelId idle = server.add_channel(counter_channel("test/idle"));
  Publisher publisher(server, counter, 100.0, 1000);

  const auto r =
      test::run_node("foxglove_bridge_client.js",
                     "--url " + url(server) + " --topics test/counter --seconds 2 --clients 6");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  ASSERT_EQ(r.report["clients"].size(), 6u) << r.output;
  for (const auto& c : r.report["clients"]) {
    EXPECT_EQ(c["serverInfo"]["name"], "fovea test");
    EXPECT_EQ(c["serverInfo"]["capabilities"], json::array());
    EXPECT_EQ(c["serverInfo"]["metadata"]["domain"], "220");
    EXPECT_EQ(c["errors"], json::array()) << c;
    const auto& ch = c["channels"][std::to_string(counter)];
    EXPECT_EQ(ch["topic"], "test/counter");
    EXPECT_EQ(ch["encoding"], "cdr");
    EXPECT_EQ(ch["schemaEncoding"], "omgidl");
    EXPECT_EQ(ch["schemaName"], "test::Counter");
    EXPECT_FALSE(ch.contains("schemaError")) << ch;
    EXPECT_EQ(c["channels"][std::to_string(idle)]["topic"], "test/idle");
    const auto& got = c["received"]["test/counter"];
    // 2 s at 100 Hz; generous for 2 busy cores.
    EXPECT_GE(got["count"].get<int>(), 60) << got;
    EXPECT_EQ(got["decodeErrors"], 0) << got;
    EXPECT_GT(got["last"]["count"].get<int>(), 0);
    EXPECT_EQ(got["last"]["padding"]["length"], 1000);
    EXPECT_FALSE(c["received"].contains("test/idle"));
  }
  // Disconnects end the subscriptions: the channel was activated once and released once.
  ASSERT_TRUE(wait_for([&] { return server.stats().clients.empty(); }));
  EXPECT_FALSE(server.has_subscribers(counter));
  const auto e = events.get();
  ASSERT_FALSE(e.empty());
  EXPECT_EQ(e.front(), std::make_pair(counter, true));
  ASSERT_TRUE(wait_for([&] { return events.get().back() == std::make_pair(counter, false); }));
  for (const auto& [c, active] : events.get()) EXPECT_EQ(c, counter);
}

TEST(FoxgloveServer, ClientErrorsGetAStatusAndTheConnectionStays) {
  Server server(local_options());
  const ChannelId counter = server.add_channel(counter_channel("test/counter"));
  Publisher publisher(server, counter, 50.0, 10);
  const auto r = test::run_node("foxglove_bridge_client.js", "--url " + url(server) +
                                                                 " --topics test/counter "
                                                                 "--seconds 1 --probe-errors");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto& c = r.report["clients"][0];
  EXPECT_TRUE(has_status(c, "channel 987654 is not advertised")) << c["statuses"];
  EXPECT_TRUE(has_status(c, "no subscription 4242")) << c["statuses"];
  EXPECT_TRUE(has_status(c, "unsupported op 'getParameters'")) << c["statuses"];
  EXPECT_TRUE(has_status(c, "not JSON")) << c["statuses"];
  EXPECT_GE(c["received"]["test/counter"]["count"].get<int>(), 10) << c;
}

TEST(FoxgloveServer, ChannelsAddedAndRemovedLiveReachConnectedClients) {
  Server server(local_options());
  auto client = std::async(std::launch::async, [&] {
    return test::run_node("foxglove_bridge_client.js", "--url " + url(server) +
                                                           " --wait-topics test/late "
                                                           "--topics test/late --seconds 2");
  });
  ASSERT_TRUE(wait_for([&] { return server.stats().clients.size() == 1; }));
  const ChannelId late = server.add_channel(counter_channel("test/late"));
  ASSERT_TRUE(wait_for([&] { return server.has_subscribers(late); }));
  {
    Publisher publisher(server, late, 50.0, 10);
    std::this_thread::sleep_for(300ms);
  }
  server.remove_channel(late);
  EXPECT_FALSE(server.has_subscribers(late));
  const auto r = client.get();
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto& c = r.report["clients"][0];
  EXPECT_GE(c["received"]["test/late"]["count"].get<int>(), 3) << c;
  EXPECT_EQ(c["channels"][std::to_string(late)]["unadvertised"], true) << c;
}

TEST(FoxgloveServer, AStalledClientLosesFramesWithoutSlowingThePublisherOrTheOthers) {
  std::atomic<int> drop_logs{0};
  ServerOptions options = local_options();
  options.max_queued_bytes = 2u << 20;
  options.log = [&](const std::string& line) {
    if (line.find("dropped (") != std::string::npos) ++drop_logs;
  };
  Server server(options);
  const ChannelId blob = server.add_channel(counter_channel("test/blob"));
  // 100 kB at 100 Hz: 10 MB/s, far more than the socket buffers of a client that stops reading.
  const double rate_hz = 100.0;
  const auto start = std::chrono::steady_clock::now();
  Publisher publisher(server, blob, rate_hz, 100'000);
  const std::string common = "--url " + url(server) + " --topics test/blob --seconds 4";
  auto stalled = std::async(std::launch::async, [&] {
    return test::run_node("foxglove_bridge_client.js",
                          common + " --stall-after 5 --drain-seconds 2");
  });
  auto fast = std::async(std::launch::async,
                         [&] { return test::run_node("foxglove_bridge_client.js", common); });
  const auto f = fast.get();
  const auto s = stalled.get();
  const double elapsed_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  ASSERT_EQ(f.exit_code, 0) << f.output;
  ASSERT_EQ(s.exit_code, 0) << s.output;
  const auto& fr = f.report["clients"][0]["received"]["test/blob"];
  const auto& sr = s.report["clients"][0]["received"]["test/blob"];
  std::cout << "published " << publisher.ticks() << " in " << elapsed_s << " s; reading client got "
            << fr["count"] << " (" << fr["rateHz"] << " Hz), stalled client " << sr["count"]
            << "; dropped " << server.stats().dropped << "\n";
  // The reading client keeps most of the rate over its 4 s (400 messages).
  EXPECT_GE(fr["count"].get<int>(), 200) << fr;
  EXPECT_EQ(fr["decodeErrors"], 0);
  // The stalled one lost messages, was told so once it read again, and the log says so.
  EXPECT_LT(sr["count"].get<int>(), fr["count"].get<int>()) << sr;
  EXPECT_GT(server.stats().dropped, 0u);
  EXPECT_TRUE(has_status(s.report["clients"][0], "messages dropped")) << s.report;
  EXPECT_GT(drop_logs.load(), 0);
  // The publisher never waited for the stalled socket: it kept its own rate throughout.
  EXPECT_GE(publisher.ticks(), 0.7 * rate_hz * elapsed_s)
      << publisher.ticks() << " ticks in " << elapsed_s << " s";
}

TEST(FoxgloveServer, MessageDataFrameIsLittleEndianOpcodeIdStampPayload) {
  const std::vector<std::uint8_t> payload = {9, 8, 7};
  const std::string f =
      message_data_frame(0x04030201u, 0x0c0b0a0908070605ull, payload.data(), payload.size());
  const std::string expected("\x01\x01\x02\x03\x04\x05\x06\x07\x08\x09\x0a\x0b\x0c\x09\x08\x07",
                             16);
  EXPECT_EQ(f, expected);
}

TEST(FoxgloveServer, APortInUseIsAClearError) {
  Server first(local_options());
  try {
    ServerOptions same = local_options();
    same.port = first.port();
    Server second(same);
    FAIL() << "a second server listened on the same port";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(
        std::string(e.what()).find("cannot listen on 127.0.0.1:" + std::to_string(first.port())),
        std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace fovea::foxglove
