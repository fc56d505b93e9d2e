// fovea record: every fovea topic of a domain (or the ones named) into an MCAP file, as Foxglove
// reads it: schemas in OMG IDL from discovery, messages in CDR as DDS carried them, and each eye of
// every stereo topic also as a foxglove.RawImage or foxglove.CompressedImage channel.
//
// DDS callbacks only copy the sample into a queue; one writer thread converts images, compresses
// chunks and writes, so a slow disk or a JPEG encoder never holds up a reader. What is lost is
// counted: sequence gaps the readers saw (DDS), and samples the queue had no room for.
#include <signal.h>

#include <CLI/CLI.hpp>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <iomanip>
#include <iostream>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <sstream>
#include <thread>
#include <variant>

#include "commands.hpp"
#include "fovea/msg/cdr.hpp"
#include "fovea/observe.hpp"
#include "foxglove/images.hpp"
#include "mcap/mcap.hpp"

namespace fovea::cli {
namespace {

constexpr int kExitBadInput = 2;

struct RecordOptions {
  std::string out;
  std::vector<std::string> topics;
  std::vector<std::string> types;  ///< TOPIC=TYPE: subscribed at once
  double for_s = -1;
  int domain = 0;
  std::string security;
  std::string images = "raw";
  std::string compression = "zstd";
  int jpeg_quality = 90;
  int depth = 16;
  double queue_mb = 1024;
};

class BadInput : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

bool is_stereo_type(const std::string& type) {
  return type == "fovea::msg::StereoImage" || type == "fovea::msg::StereoImageHD";
}

// A topic being recorded: its counters are written by DDS threads and read at the end.
struct Stream {
  std::string topic, type;
  std::unique_ptr<observe::RawReader> reader;
  std::atomic<std::uint64_t> received{0}, lost{0}, overflow{0}, written{0};
};

struct AddChannel {
  int stream;
  std::string topic, type, idl;
  std::map<std::string, std::string> metadata;
};

struct Sample {
  Stream* stream;  // a deque element: its address stays while others are added
  int id;
  std::int64_t log_ns, publish_ns;
  std::uint32_t sequence;
  std::vector<std::uint8_t> cdr;
};

using Item = std::variant<AddChannel, Sample>;

// The queue between DDS callbacks and the writer thread, bounded in bytes.
class Queue {
 public:
  explicit Queue(std::size_t max_bytes) : max_bytes_(max_bytes) {}
  bool push(Item item, std::size_t bytes) {
    {
      std::lock_guard lock(mutex_);
      if (bytes > 0 && bytes_ + bytes > max_bytes_) return false;
      bytes_ += bytes;
      high_water_ = std::max(high_water_, bytes_);
      items_.push_back({std::move(item), bytes});
    }
    cv_.notify_one();
    return true;
  }
  /// Blocks until an item is there or the queue is closed and empty (then false).
  bool pop(Item& out) {
    std::unique_lock lock(mutex_);
    cv_.wait(lock, [&] { return !items_.empty() || closed_; });
    if (items_.empty()) return false;
    out = std::move(items_.front().first);
    bytes_ -= items_.front().second;
    items_.pop_front();
    return true;
  }
  void close() {
    {
      std::lock_guard lock(mutex_);
      closed_ = true;
    }
    cv_.notify_all();
  }
  std::size_t high_water() const {
    std::lock_guard lock(mutex_);
    return high_water_;
  }

 private:
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<std::pair<Item, std::size_t>> items_;
  std::size_t bytes_ = 0, high_water_ = 0, max_bytes_;
  bool closed_ = false;
};

// The writer thread's side: MCAP channels per stream, and the Foxglove eye channels of stereo
// streams.
class FileWriter {
 public:
  FileWriter(mcap::Writer& writer, const RecordOptions& options)
      : writer_(writer),
        options_(options),
        stereo_(std::make_unique<msg::StereoImage>()),
        stereo_hd_(std::make_unique<msg::StereoImageHD>()) {}

  void add(const AddChannel& a) {
    Channels& c = channels_[a.stream];
    c.type = a.type;
    // JPEG keeps a file small only without the raw pair beside it (1.8 MB a frame): the pair's
    // own channel is left out, so such a file shows in Foxglove but replays no stereo.
    if (!(is_stereo_type(a.type) && options_.images == "jpeg")) {
      const auto schema = writer_.add_schema(a.type, "omgidl", a.idl);
      c.main = writer_.add_channel(schema, a.topic, "cdr", a.metadata);
    }
    if (is_stereo_type(a.type) && options_.images != "off") {
      const auto& fs = options_.images == "jpeg" ? foxglove::compressed_image_schema()
                                                 : foxglove::raw_image_schema();
      const auto eye_schema = writer_.add_schema(fs.name, fs.encoding, fs.text);
      for (int eye = 0; eye < 2; ++eye) {
        c.eyes[eye] = writer_.add_channel(
            eye_schema, a.topic + (eye == 0 ? "/left" : "/right"), "cdr",
            {{"fovea_derived_from", a.topic}, {"fovea_eye", eye == 0 ? "left" : "right"}});
      }
    }
  }

  void write(const Sample& s, Stream& stream) {
    const Channels& c = channels_.at(s.id);
    if (c.main != 0) {
      writer_.write({c.main, s.sequence, static_cast<std::uint64_t>(s.log_ns),
                     static_cast<std::uint64_t>(s.publish_ns), s.cdr});
    }
    stream.written.fetch_add(1, std::memory_order_relaxed);
    if (c.eyes[0] == 0) return;
    bool ok = false;
    std::string error;
    for (int eye = 0; eye < 2; ++eye) {
      foxglove::EyeImage image;
      const auto which = eye == 0 ? foxglove::Eye::left : foxglove::Eye::right;
      if (c.type == "fovea::msg::StereoImage") {
        ok = (eye == 1 || msg::from_cdr(s.cdr, *stereo_)) &&
             foxglove::eye_of(*stereo_, which, image, &error);
      } else {
        ok = (eye == 1 || msg::from_cdr(s.cdr, *stereo_hd_)) &&
             foxglove::eye_of(*stereo_hd_, which, image, &error);
      }
      if (!ok) break;
      if (options_.images == "jpeg") {
        ok = foxglove::compressed_image_cdr(image, options_.jpeg_quality, eye_cdr_);
        if (!ok) error = "JPEG encoding failed";
      } else {
        foxglove::raw_image_cdr(image, eye_cdr_);
      }
      if (!ok) break;
      writer_.write({c.eyes[eye], s.sequence, static_cast<std::uint64_t>(s.log_ns),
                     static_cast<std::uint64_t>(s.publish_ns), eye_cdr_});
    }
    if (!ok && bad_images_++ == 0)
      std::cerr << "fovea record: " << stream.topic << ": sample " << s.sequence
                << " has no Foxglove image: " << (error.empty() ? "it does not decode" : error)
                << " (further ones counted)\n";
  }

  std::uint64_t bad_images() const { return bad_images_; }

 private:
  struct Channels {
    std::uint16_t main = 0;
    std::uint16_t eyes[2] = {0, 0};
    std::string type;
  };
  mcap::Writer& writer_;
  const RecordOptions& options_;
  std::map<int, Channels> channels_;
  std::unique_ptr<msg::StereoImage> stereo_;
  std::unique_ptr<msg::StereoImageHD> stereo_hd_;
  std::vector<std::uint8_t> eye_cdr_;
  std::uint64_t bad_images_ = 0;
};

int record(const RecordOptions& o) {
  const sigset_t signals = block_shutdown_signals();
  auto compression = mcap::parse_compression(o.compression);
  if (!compression)
    throw BadInput("--compression '" + o.compression + "': valid are zstd, lz4, none");
  std::map<std::string, std::string> fixed_types;
  for (const auto& t : o.types) {
    const auto eq = t.find('=');
    if (eq == std::string::npos || eq == 0 || eq + 1 == t.size())
      throw BadInput("--type '" + t +
                     "': expected TOPIC=TYPE, e.g. fovea/clock=fovea::msg::ClockTick");
    const std::string type = t.substr(eq + 1);
    if (!observe::describe_fovea_type(type))
      throw BadInput("--type '" + t + "': '" + type +
                     "' is not one of fovea's message types (fovea::msg::JointState, ...)");
    fixed_types[t.substr(0, eq)] = type;
  }
  const std::set<std::string> wanted(o.topics.begin(), o.topics.end());

  mcap::Writer writer(o.out, {.compression = *compression});  // throws naming the file
  observe::ObserverOptions observer_options;
  observer_options.domain = o.domain;
  observer_options.name = "fovea/record";
  observe::Observer observer(observer_options, observe::ObserverSecurity(o.security));
  Queue queue(static_cast<std::size_t>(o.queue_mb * 1024 * 1024));
  std::deque<Stream> streams;  // stable addresses: callbacks hold them
  std::map<std::string, int> by_topic;
  std::set<std::string> waiting_for_type;

  FileWriter file(writer, o);
  std::atomic<bool> write_failed{false};
  std::string write_error;
  // Time the writer thread spends converting, compressing and writing: below the wall time it
  // keeps up for as long as the recording lasts, whatever the queue absorbed.
  double busy_s = 0;
  std::thread writer_thread([&] {
    Item item;
    while (queue.pop(item)) {
      if (write_failed) continue;  // drain, so that no callback waits on a full queue
      const auto t0 = std::chrono::steady_clock::now();
      try {
        if (auto* a = std::get_if<AddChannel>(&item)) {
          file.add(*a);
        } else {
          auto& s = std::get<Sample>(item);
          file.write(s, *s.stream);
        }
      } catch (const mcap::Error& e) {
        write_error = e.what();
        write_failed = true;
      }
      busy_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    }
  });

  auto subscribe = [&](const std::string& topic, const std::string& type,
                       std::shared_ptr<const observe::TypeDescription> description,
                       const std::vector<observe::Endpoint>& writers) {
    if (!description) description = observe::describe_fovea_type(type);
    if (!description) {
      if (waiting_for_type.insert(topic).second)
        std::cerr << "fovea record: " << topic << " (" << type
                  << "): no type description yet; waiting for discovery to bring one\n";
      return;
    }
    const int id = static_cast<int>(streams.size());
    Stream& stream = streams.emplace_back();
    stream.topic = topic;
    stream.type = type;
    by_topic[topic] = id;
    AddChannel add{id, topic, type, description->idl(), {{"dds_type", type}}};
    bool reliable = writers.empty();
    for (const auto& w : writers) reliable |= w.reliable;
    add.metadata["dds_reliable"] = reliable ? "true" : "false";
    queue.push(std::move(add), 0);
    stream.reader =
        observer.subscribe(topic, type, {.reliable = true, .depth = o.depth},
                           [&queue, &stream, id](const observe::Sample& s) {
                             stream.received.fetch_add(1, std::memory_order_relaxed);
                             if (s.lost_before)
                               stream.lost.fetch_add(s.lost_before, std::memory_order_relaxed);
                             Sample item{&stream,
                                         id,
                                         s.received_ns,
                                         s.source_ns,
                                         static_cast<std::uint32_t>(s.sequence),
                                         std::vector<std::uint8_t>(s.cdr.begin(), s.cdr.end())};
                             const std::size_t bytes = item.cdr.size();
                             if (!queue.push(std::move(item), bytes))
                               stream.overflow.fetch_add(1, std::memory_order_relaxed);
                           });
    std::cerr << "fovea record: " << topic << " (" << type << ")\n";
  };

  for (const auto& [topic, type] : fixed_types) subscribe(topic, type, nullptr, {});
  std::cerr << "fovea record: recording domain " << o.domain << " to " << o.out
            << (o.topics.empty() ? " (every fovea topic)" : "")
            << (o.for_s > 0 ? " for " + (std::ostringstream() << o.for_s).str() + " s"
                            : " until SIGINT/SIGTERM")
            << std::endl;

  const auto start = std::chrono::steady_clock::now();
  const auto deadline = start + std::chrono::duration<double>(o.for_s);
  for (;;) {
    for (const auto& t : observer.topics()) {
      if (by_topic.count(t.name)) continue;
      const bool want = wanted.empty() ? t.type.rfind("fovea::", 0) == 0 : wanted.count(t.name) > 0;
      if (want) subscribe(t.name, t.type, t.description, t.writers);
    }
    if (write_failed) break;
    const timespec poll{0, 50'000'000};
    if (sigtimedwait(&signals, nullptr, &poll) > 0) break;
    if (o.for_s > 0 && std::chrono::steady_clock::now() >= deadline) break;
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  for (auto& s : streams) s.reader.reset();  // no callback runs after this
  queue.close();
  writer_thread.join();
  if (write_failed) {
    std::cerr << "fovea record: " << write_error << "\n";
    return 1;
  }
  writer.close();

  for (const auto& t : wanted)
    if (!by_topic.count(t))
      std::cerr << "fovea record: topic '" << t << "' was never seen on domain " << o.domain
                << "\n";
  std::uint64_t lost = 0, overflow = 0;
  std::cerr << std::left << std::setw(36) << "topic" << std::right << std::setw(10) << "received"
            << std::setw(10) << "written" << std::setw(10) << "lost" << std::setw(10) << "overflow"
            << "\n";
  for (const auto& s : streams) {
    std::cerr << std::left << std::setw(36) << s.topic << std::right << std::setw(10) << s.received
              << std::setw(10) << s.written << std::setw(10) << s.lost << std::setw(10)
              << s.overflow << "\n";
    lost += s.lost;
    overflow += s.overflow;
  }
  const double mb = static_cast<double>(writer.bytes_written()) / 1e6;
  std::cerr << std::fixed << std::setprecision(1) << "fovea record: " << o.out << ": "
            << writer.statistics().message_count << " messages, " << mb << " MB in " << seconds
            << " s (" << (seconds > 0 ? mb * 60 / seconds : 0) << " MB/min); drops: " << lost
            << " lost in DDS, " << overflow << " queue overflow; queue peak "
            << static_cast<double>(queue.high_water()) / 1e6 << " MB; writer thread busy "
            << (seconds > 0 ? 100 * busy_s / seconds : 0) << " % of the time";
  if (file.bad_images())
    std::cerr << "; " << file.bad_images() << " samples without a Foxglove image";
  std::cerr << "\n";
  return 0;
}

void finish(const std::function<int()>& body) {
  int code = 0;
  try {
    code = body();
  } catch (const BadInput& e) {
    std::cerr << "fovea record: " << e.what() << "\n";
    code = kExitBadInput;
  } catch (const std::exception& e) {
    std::cerr << "fovea record: " << e.what() << "\n";
    code = 1;
  }
  throw CLI::RuntimeError(code);
}

}  // namespace

void add_record_command(CLI::App& app) {
  const auto o = std::make_shared<RecordOptions>();
  auto* r =
      app.add_subcommand("record", "record a domain's topics to an MCAP file (Foxglove reads it)");
  r->add_option("--out", o->out, "MCAP file to write")->required();
  r->add_option("topics", o->topics,
                "topics to record (default: every fovea topic, as discovered)");
  r->add_option("--type", o->types,
                "TOPIC=TYPE: subscribe at once, before discovery, to catch a graph's first samples "
                "(repeatable)")
      ->allow_extra_args(false);
  r->add_option("--for", o->for_s, "stop after this many seconds (default: until SIGINT/SIGTERM)")
      ->check(CLI::PositiveNumber);
  r->add_option("--domain", o->domain, "DDS domain id")->check(CLI::Range(0, 232));
  add_discovery_server_option(r);
  r->add_option("--security", o->security,
                "DDS Security: join a secured graph as the monitor identity of this folder "
                "(scripts/make-certs DIR)");
  r->add_option("--images", o->images,
                "Foxglove image channels per eye of stereo topics: raw (beside the pair), jpeg "
                "(instead of the "
                "pair: small files, no stereo to replay) or off")
      ->check(CLI::IsMember({"raw", "jpeg", "off"}));
  r->add_option("--jpeg-quality", o->jpeg_quality, "JPEG quality for --images jpeg (1-100)")
      ->check(CLI::Range(1, 100));
  r->add_option("--compression", o->compression, "chunk compression: zstd, lz4 or none")
      ->check(CLI::IsMember({"zstd", "lz4", "none"}));
  r->add_option("--depth", o->depth, "each reader's keep-last history")->check(CLI::Range(1, 1000));
  r->add_option("--queue-mb", o->queue_mb, "samples held for the writer thread at most (MB)")
      ->check(CLI::PositiveNumber);
  r->callback([o] { finish([&] { return record(*o); }); });
}

}  // namespace fovea::cli
