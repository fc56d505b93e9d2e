// fovea bridge: every topic of a DDS domain on a Foxglove WebSocket server (issue 11 §2).
//
// Topics are advertised as discovery brings them, with their OMG IDL schema from the TypeObject
// their writers announce, and unadvertised when their last writer goes. A client's subscription
// opens a best-effort reader on that topic, closed when the last client unsubscribes. Stereo
// topics also get `<topic>/left` and `<topic>/right` in Foxglove's image schema.
//
// Threads: DDS callbacks only record what changed or hand a sample over (Server::publish copies
// and returns; a stereo pair is copied into a latest-only slot for the converter), so a slow
// client or a slow JPEG encoder never holds up a DDS thread, and the best-effort readers never
// hold up the graph's writers. This thread opens and closes readers and channels; one converter
// thread turns pairs into images.
#include <signal.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <iostream>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <thread>

#include "bridge.hpp"
#include "commands.hpp"
#include "fovea/msg/cdr.hpp"
#include "fovea/observe.hpp"
#include "foxglove/images.hpp"
#include "foxglove/server.hpp"

namespace fovea::cli {
namespace {

using foxglove::ChannelId;
using Clock = std::chrono::steady_clock;

constexpr std::string_view kStereo = msg::MessageTraits<msg::StereoImage>::name;
constexpr std::string_view kStereoHD = msg::MessageTraits<msg::StereoImageHD>::name;

std::int64_t now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// The latest pair of one stereo topic waiting for the converter; older ones are overwritten.
struct PendingPair {
  std::vector<std::uint8_t> cdr;
  std::int64_t received_ns = 0;
  bool full = false;
  std::uint64_t overwritten = 0;
};

// One topic seen by discovery.
struct Topic {
  std::string type;
  std::shared_ptr<const observe::TypeDescription> description;
  bool alive = false;     // has a writer and a description
  ChannelId channel = 0;  // 0: not advertised
  ChannelId left = 0, right = 0;
  std::unique_ptr<observe::RawReader> reader;
  std::shared_ptr<PendingPair> pending;  // stereo topics with image channels
};

class Bridge {
 public:
  explicit Bridge(const BridgeArgs& args)
      : args_(args),
        server_(server_options(args)),
        observer_(observe::ObserverOptions{args.domain, "fovea/bridge", "", ""}, observe::ObserverSecurity(args.security)) {
    server_.set_subscription_handler([this](ChannelId, bool) { wake(); });
    observer_.on_topic([this](const observe::TopicInfo& info) {
      {
        std::lock_guard lock(mutex_);
        discovered_[info.name] = info;
      }
      wake();
    });
    converter_ = std::thread([this] { convert_loop(); });
  }

  ~Bridge() {
    {
      std::lock_guard lock(convert_mutex_);
      stopping_ = true;
    }
    convert_cv_.notify_all();
    converter_.join();
    // Readers first: after this no DDS callback reaches the server.
    for (auto& [name, t] : topics_) t.reader.reset();
  }

  std::uint16_t port() const { return server_.port(); }

  // Brings channels and readers in line with discovery and the clients' subscriptions. Runs on
  // the command's thread whenever something changed, and at least every `period`.
  void reconcile(std::chrono::milliseconds period) {
    std::map<std::string, observe::TopicInfo> discovered;
    {
      std::unique_lock lock(mutex_);
      cv_.wait_for(lock, period, [this] { return changed_; });
      changed_ = false;
      discovered = discovered_;
    }
    for (const auto& [name, info] : discovered) {
      Topic& t = topics_[name];
      const bool alive = !info.writers.empty() && info.description != nullptr;
      if (alive && !t.alive) advertise(name, info, t);
      if (!alive && t.alive) unadvertise(name, t);
    }
    for (auto& [name, t] : topics_) {
      if (!t.alive) continue;
      const bool wanted = server_.has_subscribers(t.channel) ||
                          (t.left && server_.has_subscribers(t.left)) ||
                          (t.right && server_.has_subscribers(t.right));
      if (wanted && !t.reader) open_reader(name, t);
      if (!wanted && t.reader) {
        t.reader.reset();
        log("closed the reader of " + name);
      }
    }
  }

  void print_summary() const {
    const auto stats = server_.stats();
    std::cout << "fovea bridge: " << stats.published << " messages published to clients, "
              << stats.dropped << " dropped for slow clients, " << pairs_converted_.load()
              << " stereo pairs converted (" << pairs_skipped_.load()
              << " skipped while the converter was busy)\n";
  }

 private:
  static foxglove::ServerOptions server_options(const BridgeArgs& args) {
    foxglove::ServerOptions o;
    o.host = args.host;
    o.port = static_cast<std::uint16_t>(args.port);
    o.name = "fovea bridge (domain " + std::to_string(args.domain) + ")";
    o.metadata = {{"domain", std::to_string(args.domain)}, {"images", args.images}};
    if (args.images == "jpeg") o.metadata["jpeg_quality"] = std::to_string(args.jpeg_quality);
    return o;
  }

  void wake() {
    {
      std::lock_guard lock(mutex_);
      changed_ = true;
    }
    cv_.notify_all();
  }

  static void log(const std::string& line) { std::cerr << "fovea bridge: " << line << "\n"; }

  void advertise(const std::string& name, const observe::TopicInfo& info, Topic& t) {
    t.type = info.type;
    t.description = info.description;
    std::string idl;
    try {
      idl = info.description->idl();
    } catch (const std::exception& e) {
      log("topic " + name + " (" + info.type + ") is not offered: its type has no IDL (" +
          e.what() + ")");
      t.alive = true;  // do not retry every pass; unadvertise() resets it when the writers go
      return;
    }
    foxglove::ChannelSpec spec;
    spec.topic = name;
    spec.schema_name = info.description->name();
    spec.schema = idl;
    t.channel = server_.add_channel(spec);
    t.alive = true;
    std::string extra;
    if (args_.images != "off" && (info.type == kStereo || info.type == kStereoHD)) {
      const auto& schema = args_.images == "jpeg" ? foxglove::compressed_image_schema()
                                                  : foxglove::raw_image_schema();
      foxglove::ChannelSpec eye;
      eye.schema_name = schema.name;
      eye.schema_encoding = schema.encoding;
      eye.schema = schema.text;
      eye.topic = name + "/left";
      t.left = server_.add_channel(eye);
      eye.topic = name + "/right";
      t.right = server_.add_channel(eye);
      t.pending = std::make_shared<PendingPair>();
      extra = ", with " + name + "/left and /right as " + schema.name;
    }
    log("advertised " + name + " (" + info.type + ")" + extra);
  }

  void unadvertise(const std::string& name, Topic& t) {
    t.reader.reset();
    for (ChannelId* c : {&t.channel, &t.left, &t.right}) {
      if (*c) server_.remove_channel(*c);
      *c = 0;
    }
    {
      std::lock_guard lock(convert_mutex_);
      if (t.pending) stereo_.erase(name);
    }
    t.pending.reset();
    t.alive = false;
    log("unadvertised " + name + ": its last writer is gone");
  }

  void open_reader(const std::string& name, Topic& t) {
    const ChannelId channel = t.channel;
    const ChannelId left = t.left, right = t.right;
    auto pending = t.pending;
    if (pending) {
      std::lock_guard lock(convert_mutex_);
      stereo_[name] = StereoTopic{t.type, left, right, pending};
    }
    try {
      t.reader = observer_.subscribe(
          name, t.type, observe::ReaderOptions{false, 1},
          [this, channel, left, right, pending](const observe::Sample& s) {
            const auto received =
                static_cast<std::uint64_t>(s.received_ns ? s.received_ns : now_ns());
            server_.publish(channel, received, s.cdr);
            if (pending && (server_.has_subscribers(left) || server_.has_subscribers(right))) {
              {
                std::lock_guard lock(convert_mutex_);
                if (pending->full) ++pending->overwritten;
                pending->cdr.assign(s.cdr.begin(), s.cdr.end());
                pending->received_ns = static_cast<std::int64_t>(received);
                pending->full = true;
              }
              convert_cv_.notify_one();
            }
          });
      log("opened a best-effort reader on " + name);
    } catch (const std::exception& e) {
      log("cannot read " + name + ": " + e.what());
    }
  }

  struct StereoTopic {
    std::string type;
    ChannelId left = 0, right = 0;
    std::shared_ptr<PendingPair> pending;
  };

  void convert_loop() {
    auto sd = std::make_unique<msg::StereoImage>();
    auto hd = std::make_unique<msg::StereoImageHD>();
    std::vector<std::uint8_t> cdr, out;
    std::map<std::string, std::uint64_t> reported_errors;
    for (;;) {
      std::string name;
      StereoTopic topic;
      std::int64_t received_ns = 0;
      {
        std::unique_lock lock(convert_mutex_);
        auto ready = [&] {
          for (const auto& [n, st] : stereo_) {
            if (st.pending->full) return true;
          }
          return false;
        };
        convert_cv_.wait(lock, [&] { return stopping_ || ready(); });
        if (stopping_) return;
        for (auto& [n, st] : stereo_) {
          if (!st.pending->full) continue;
          name = n;
          topic = st;
          std::swap(cdr, st.pending->cdr);
          received_ns = st.pending->received_ns;
          pairs_skipped_ += st.pending->overwritten;
          st.pending->overwritten = 0;
          st.pending->full = false;
          break;
        }
      }
      std::string error;
      const bool ok = topic.type == kStereo
                          ? convert(*sd, name, topic, cdr, received_ns, out, error)
                          : convert(*hd, name, topic, cdr, received_ns, out, error);
      if (!ok && reported_errors[name]++ == 0) {
        log("stereo topic " + name + ": " + error + " (further errors of this topic not shown)");
      }
    }
  }

  template <class Stereo>
  bool convert(Stereo& stereo, const std::string& name, const StereoTopic& topic,
               const std::vector<std::uint8_t>& cdr, std::int64_t received_ns,
               std::vector<std::uint8_t>& out, std::string& error) {
    if (!msg::from_cdr(std::span<const std::uint8_t>(cdr), stereo)) {
      error = "a sample of " + std::to_string(cdr.size()) + " bytes is not a " + topic.type;
      return false;
    }
    for (auto [eye, channel] : {std::pair{foxglove::Eye::left, topic.left},
                                std::pair{foxglove::Eye::right, topic.right}}) {
      if (!server_.has_subscribers(channel)) continue;
      foxglove::EyeImage image;
      if (!foxglove::eye_of(stereo, eye, image, &error)) return false;
      if (args_.images == "jpeg") {
        if (!foxglove::compressed_image_cdr(image, args_.jpeg_quality, out)) {
          error = "OpenCV could not encode a " + std::to_string(image.width) + "x" +
                  std::to_string(image.height) + " eye as JPEG";
          return false;
        }
      } else {
        foxglove::raw_image_cdr(image, out);
      }
      server_.publish(channel, static_cast<std::uint64_t>(received_ns), out);
    }
    ++pairs_converted_;
    (void)name;
    return true;
  }

  BridgeArgs args_;
  // State the DDS callbacks use is declared before the observer, which goes first (after the
  // readers) and takes its callbacks with it.
  std::mutex mutex_;            // discovered_, changed_
  std::condition_variable cv_;  // reconcile()
  std::map<std::string, observe::TopicInfo> discovered_;
  bool changed_ = true;
  std::atomic<bool> stopping_{false};

  std::mutex convert_mutex_;                   // stereo_ and the PendingPair contents
  std::condition_variable convert_cv_;         // convert_loop()
  std::map<std::string, StereoTopic> stereo_;  // topics whose reader feeds the converter
  std::atomic<std::uint64_t> pairs_converted_{0};
  std::atomic<std::uint64_t> pairs_skipped_{0};

  foxglove::Server server_;
  observe::Observer observer_;
  std::map<std::string, Topic> topics_;  // the command's thread only; readers of observer_
  std::thread converter_;
};

}  // namespace

int run_bridge(const BridgeArgs& args) {
  if (args.images != "raw" && args.images != "jpeg" && args.images != "off") {
    std::cerr << "fovea bridge: --images " << args.images << ": must be raw, jpeg or off\n";
    return 2;
  }
  const sigset_t signals = block_shutdown_signals();
  try {
    Bridge bridge(args);
    std::cout << "fovea bridge: Foxglove WebSocket server on ws://" << args.host << ":"
              << bridge.port() << " for DDS domain " << args.domain << " (images: " << args.images
              << ")" << std::endl;
    const auto end = args.for_s > 0 ? Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                                         std::chrono::duration<double>(args.for_s))
                                    : Clock::time_point::max();
    const timespec no_wait{0, 0};
    while (Clock::now() < end) {
      bridge.reconcile(std::chrono::milliseconds(100));
      if (sigtimedwait(&signals, nullptr, &no_wait) > 0) break;
    }
    bridge.print_summary();
  } catch (const std::exception& e) {
    std::cerr << "fovea bridge: " << e.what() << "\n";
    return 1;
  }
  return 0;
}

}  // namespace fovea::cli
