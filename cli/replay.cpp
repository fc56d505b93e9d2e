// fovea replay: publishes an MCAP recording's samples again on their topics, as raw DDS writers of
// the recorded types, with their original relative timing (scaled by --rate), or, with
// --lockstep, in the simulator's place: graph time (the recorded ClockTicks) and the samples in
// the order the simulator published them, waiting after each image for the graph's answers.
//
// Lockstep replay is what makes a recording reproducible: a lockstep graph's outputs depend only
// on the samples it gets and their order between its answers, not on wall time (hal/sim's
// sim_head). The simulator publishes, per event, the ClockTick and the samples of that graph time,
// and after each delivered image waits for the commands stamped with the image's stamp. The
// replayer does the same from the file: samples in the order of the graph time they carry
// (ClockTick.now_ns, else the later of hdr.stamp_ns and hdr.delivered_ns), a ClockTick before the
// samples of its time and the image last among them, and after each image it waits for as many
// answers stamped with it as the recording holds.
#include <signal.h>

#include <CLI/CLI.hpp>
#include <chrono>
#include <condition_variable>
#include <cstring>
#include <iomanip>
#include <iostream>
#include <map>
#include <memory>
#include <mutex>
#include <queue>
#include <set>
#include <sstream>
#include <thread>

#include "commands.hpp"
#include "fovea/msg/cdr.hpp"
#include "fovea/observe.hpp"
#include "mcap/mcap.hpp"

namespace fovea::cli {
namespace {

constexpr int kExitBadInput = 2;

class BadInput : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct ReplayOptions {
  std::string file;
  std::vector<std::string> topics;
  double rate = 1;
  bool loop = false;
  int domain = 0;
  std::string security;
  bool lockstep = false;
  std::string answers;
  std::vector<std::string> gates;
  double answer_timeout_s = 2;
  double wait_s = 5;
};

std::string dds_type(const mcap::Channel& c, const std::map<std::uint16_t, mcap::Schema>& schemas) {
  auto t = c.metadata.find("dds_type");
  if (t != c.metadata.end()) return t->second;
  auto s = schemas.find(c.schema_id);
  return s == schemas.end() ? "" : s->second.name;
}

bool derived(const mcap::Channel& c) { return c.metadata.count("fovea_derived_from") > 0; }

// Every fovea message but ClockTick starts with a Header: stamp_ns, delivered_ns (int64, after
// the 4-byte encapsulation header; CDR aligns them from there).
bool header_stamps(std::span<const std::uint8_t> cdr, std::int64_t& stamp_ns,
                   std::int64_t& delivered_ns) {
  if (cdr.size() < 20 || cdr[1] != 0x01) return false;  // little-endian CDR only (fovea writes it)
  std::memcpy(&stamp_ns, cdr.data() + 4, 8);
  std::memcpy(&delivered_ns, cdr.data() + 12, 8);
  return true;
}

struct Outlet {
  const mcap::Channel* channel;
  std::string type;
  std::unique_ptr<observe::RawWriter> writer;
  std::uint64_t published = 0;
  bool clock = false, gate = false;
};

std::string format_seconds(double s) {
  std::ostringstream out;
  out << s;
  return out.str();
}

bool interrupted(const sigset_t& signals) {
  const timespec zero{0, 0};
  return sigtimedwait(&signals, nullptr, &zero) > 0;
}

int replay(const ReplayOptions& o) {
  const sigset_t signals = block_shutdown_signals();
  if (!(o.rate >= 0))
    throw BadInput("--rate " + std::to_string(o.rate) + ": must be >= 0 (0: as fast as possible)");
  if (o.lockstep && o.loop)
    throw BadInput(
        "--loop and --lockstep do not combine: a lockstep graph starts from its first frame");
  mcap::Reader reader(o.file);  // throws naming the file and offset

  std::map<std::string, const mcap::Channel*> by_topic;
  for (const auto& [id, c] : reader.channels()) by_topic[c.topic] = &c;
  auto topic_list = [&] {
    std::string s;
    for (const auto& [t, c] : by_topic)
      if (!derived(*c)) s += (s.empty() ? "" : ", ") + t;
    return s.empty() ? std::string("none") : s;
  };
  std::vector<const mcap::Channel*> chosen;
  if (o.topics.empty()) {
    if (o.lockstep)
      throw BadInput(
          "--lockstep needs the topics to publish (the simulator's outputs, e.g. fovea/clock "
          "fovea/head/stereo fovea/head/joint_state): the graph under replay makes the rest. "
          "Recorded: " +
          topic_list());
    for (const auto& [t, c] : by_topic)
      if (!derived(*c)) chosen.push_back(c);
  }
  for (const auto& t : o.topics) {
    auto c = by_topic.find(t);
    if (c == by_topic.end())
      throw BadInput("topic '" + t + "' is not in " + o.file + "; recorded: " + topic_list());
    if (derived(*c->second))
      throw BadInput("topic '" + t + "' is a Foxglove image channel made from '" +
                     c->second->metadata.at("fovea_derived_from") +
                     "' when recording; replay that topic");
    chosen.push_back(c->second);
  }
  if (chosen.empty()) throw BadInput(o.file + " holds no topic to replay");

  std::vector<Outlet> outlets;
  std::map<std::uint16_t, std::size_t> outlet_of;
  for (const auto* c : chosen) {
    Outlet out{c, dds_type(*c, reader.schemas()), nullptr};
    if (out.type.empty()) throw BadInput(c->topic + ": the recording names no DDS type for it");
    out.clock = out.type == "fovea::msg::ClockTick";
    outlet_of[c->id] = outlets.size();
    outlets.push_back(std::move(out));
  }

  // Lockstep: the clock, the gates and the answers the recording holds for each gate's stamp.
  const mcap::Channel* answers = nullptr;
  std::map<std::int64_t, int> expected;
  if (o.lockstep) {
    int clocks = 0;
    for (const auto& out : outlets) clocks += out.clock;
    if (clocks != 1)
      throw BadInput(
          "--lockstep needs exactly one topic of type fovea::msg::ClockTick among those replayed "
          "(" +
          std::to_string(clocks) + " given)");
    std::set<std::string> gates(o.gates.begin(), o.gates.end());
    for (auto& out : outlets) {
      out.gate = gates.empty() ? out.type == "fovea::msg::StereoImage" ||
                                     out.type == "fovea::msg::StereoImageHD"
                               : gates.erase(out.channel->topic) > 0;
    }
    if (!gates.empty())
      throw BadInput("--gate '" + *gates.begin() + "' is not among the topics replayed");
    if (std::none_of(outlets.begin(), outlets.end(), [](const Outlet& x) { return x.gate; }))
      throw BadInput(
          "--lockstep: no stereo topic among those replayed to wait for answers after; name one "
          "with --gate");
    if (!o.answers.empty()) {
      auto a = by_topic.find(o.answers);
      if (a == by_topic.end())
        throw BadInput("--answers '" + o.answers + "' is not in " + o.file +
                       "; recorded: " + topic_list());
      answers = a->second;
    } else {
      for (const auto& [t, c] : by_topic)
        if (dds_type(*c, reader.schemas()) == "fovea::msg::JointCommand") {
          if (answers)
            throw BadInput(
                "--lockstep: several JointCommand topics recorded; name the answers with "
                "--answers");
          answers = c;
        }
      if (!answers)
        throw BadInput(
            "--lockstep: no fovea::msg::JointCommand topic recorded to take as the answers; name "
            "one with --answers");
    }
    if (outlet_of.count(answers->id))
      throw BadInput("--answers '" + answers->topic +
                     "' is also replayed: the graph under replay must publish it");
    reader.read_messages(
        [&](const mcap::MessageView& m) {
          std::int64_t stamp, delivered;
          if (header_stamps(m.message.data, stamp, delivered)) ++expected[stamp];
          return true;
        },
        {answers->id});
  }

  observe::ObserverOptions observer_options;
  observer_options.domain = o.domain;
  observer_options.name = "fovea/replay";
  // It publishes: the operator identity (scripts/make-certs), not the monitor, which may only read.
  observe::Observer observer(observer_options, observe::ObserverSecurity(o.security, "operator"));
  for (auto& out : outlets) {
    const auto& md = out.channel->metadata;
    const auto rel = md.find("dds_reliable");
    out.writer =
        observer.advertise(out.channel->topic, out.type, observe::describe_fovea_type(out.type),
                           rel == md.end() || rel->second != "false");
  }
  std::mutex answer_mutex;
  std::condition_variable answer_cv;
  std::map<std::int64_t, int> received;
  std::uint64_t answers_received = 0;
  std::unique_ptr<observe::RawReader> answer_reader;
  if (answers) {
    answer_reader =
        observer.subscribe(answers->topic, dds_type(*answers, reader.schemas()),
                           {.reliable = true, .depth = 256}, [&](const observe::Sample& s) {
                             std::int64_t stamp, delivered;
                             if (!header_stamps(s.cdr, stamp, delivered)) return;
                             {
                               std::lock_guard lock(answer_mutex);
                               ++received[stamp];
                               ++answers_received;
                             }
                             answer_cv.notify_all();
                           });
  }

  // Samples written before a reader matched would be lost to it: wait for the graph's readers.
  const auto wait_deadline =
      std::chrono::steady_clock::now() + std::chrono::duration<double>(o.wait_s);
  auto unmatched = [&](bool required_only) {
    std::vector<std::string> names;
    for (const auto& out : outlets)
      if ((!required_only || out.clock || out.gate) && out.writer->matched_readers() == 0)
        names.push_back(out.channel->topic);
    return names;
  };
  while (!unmatched(false).empty() && std::chrono::steady_clock::now() < wait_deadline) {
    if (interrupted(signals)) return 130;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  auto join = [](const std::vector<std::string>& names) {
    std::string s;
    for (const auto& n : names) s += (s.empty() ? "'" : ", '") + n + "'";
    return s;
  };
  if (o.lockstep && !unmatched(true).empty())
    throw std::runtime_error("no reader of " + join(unmatched(true)) + " on domain " +
                             std::to_string(o.domain) + " after " + format_seconds(o.wait_s) +
                             " s: start the graph under replay first (--wait to wait longer)");
  for (const auto& name : unmatched(false))
    std::cerr << "fovea replay: " << name << ": no reader yet; its samples go out anyway\n";
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // readers match their writers too
  std::cerr << "fovea replay: " << o.file << " on domain " << o.domain << ", " << outlets.size()
            << " topics"
            << (o.lockstep    ? ", in lockstep (answers on " + answers->topic + ")"
                : o.rate == 0 ? ", as fast as possible"
                              : ", at rate " + std::to_string(o.rate))
            << std::endl;

  std::vector<std::uint16_t> ids;
  for (const auto& out : outlets) ids.push_back(out.channel->id);
  bool stop = false;
  std::uint64_t gated = 0, timeouts = 0, failed_writes = 0;

  auto publish = [&](Outlet& out, std::span<const std::uint8_t> data, std::uint64_t publish_time) {
    if (!out.writer->write(data, static_cast<std::int64_t>(publish_time))) ++failed_writes;
    ++out.published;
  };

  if (!o.lockstep) {
    do {
      const auto wall0 = std::chrono::steady_clock::now();
      bool first = true;
      std::uint64_t log0 = 0;
      reader.read_messages(
          [&](const mcap::MessageView& m) {
            if (first) log0 = m.message.log_time, first = false;
            if (o.rate > 0) {
              const auto due =
                  wall0 + std::chrono::nanoseconds(static_cast<std::int64_t>(
                              static_cast<double>(m.message.log_time - log0) / o.rate));
              while (std::chrono::steady_clock::now() < due) {
                if (interrupted(signals)) return !(stop = true);
                std::this_thread::sleep_until(std::min(
                    due, std::chrono::steady_clock::now() + std::chrono::milliseconds(50)));
              }
            } else if (interrupted(signals)) {
              return !(stop = true);
            }
            publish(outlets[outlet_of.at(m.message.channel_id)], m.message.data,
                    m.message.publish_time);
            return true;
          },
          ids);
    } while (o.loop && !stop);
  } else {
    // A window of samples reordered by graph time: the recorder logged them as they arrived, on
    // separate readers, so samples of one instant may have come in any order.
    struct Held {
      std::int64_t time;
      int rank;  // 0: ClockTick, 1: other, 2: gate (published last of its time)
      std::uint64_t order;
      std::size_t outlet;
      std::uint64_t publish_time;
      std::vector<std::uint8_t> data;
      bool operator>(const Held& b) const {
        return std::tie(time, rank, order) > std::tie(b.time, b.rank, b.order);
      }
    };
    std::priority_queue<Held, std::vector<Held>, std::greater<>> window;
    std::uint64_t order = 0;
    const auto timeout = std::chrono::duration<double>(o.answer_timeout_s);
    auto release = [&] {
      Held h = std::move(const_cast<Held&>(window.top()));
      window.pop();
      Outlet& out = outlets[h.outlet];
      publish(out, h.data, h.publish_time);
      if (!out.gate) return;
      std::int64_t stamp, delivered;
      header_stamps(h.data, stamp, delivered);
      const auto want = expected.find(stamp);
      if (want == expected.end()) return;  // unanswered in the recording too
      ++gated;
      std::unique_lock lock(answer_mutex);
      if (!answer_cv.wait_for(lock, timeout, [&] { return received[stamp] >= want->second; }))
        ++timeouts;
    };
    reader.read_messages(
        [&](const mcap::MessageView& m) {
          if (interrupted(signals)) return !(stop = true);
          const std::size_t at = outlet_of.at(m.message.channel_id);
          const Outlet& out = outlets[at];
          std::int64_t time = 0, stamp, delivered;
          if (out.clock) {
            msg::ClockTick tick;
            if (msg::from_cdr(m.message.data, tick)) time = tick.now_ns();
          } else if (header_stamps(m.message.data, stamp, delivered)) {
            time = std::max(stamp, delivered);
          }
          window.push({time,
                       out.clock  ? 0
                       : out.gate ? 2
                                  : 1,
                       order++, at, m.message.publish_time,
                       std::vector<std::uint8_t>(m.message.data.begin(), m.message.data.end())});
          while (window.size() > 64) release();
          return true;
        },
        ids);
    while (!stop && !window.empty()) release();
  }

  std::cerr << "fovea replay: published";
  for (const auto& out : outlets) std::cerr << " " << out.channel->topic << " " << out.published;
  if (failed_writes) std::cerr << "; " << failed_writes << " writes failed";
  if (o.lockstep)
    std::cerr << "; " << gated << " images answered, " << answers_received << " answers received, "
              << timeouts << " answer timeouts";
  std::cerr << (stop ? " (interrupted)" : "") << "\n";
  return stop ? 130 : (timeouts || failed_writes ? 1 : 0);
}

void finish(const std::function<int()>& body) {
  int code = 0;
  try {
    code = body();
  } catch (const BadInput& e) {
    std::cerr << "fovea replay: " << e.what() << "\n";
    code = kExitBadInput;
  } catch (const mcap::Error& e) {
    std::cerr << "fovea replay: " << e.what() << "\n";
    code = kExitBadInput;
  } catch (const std::exception& e) {
    std::cerr << "fovea replay: " << e.what() << "\n";
    code = 1;
  }
  throw CLI::RuntimeError(code);
}

}  // namespace

void add_replay_command(CLI::App& app) {
  const auto o = std::make_shared<ReplayOptions>();
  auto* r =
      app.add_subcommand("replay", "publish an MCAP recording's samples again on their topics");
  r->add_option("file", o->file, "MCAP file (fovea record)")->required();
  r->add_option("topics", o->topics, "topics to publish (default: every recorded DDS topic)");
  r->add_option("--rate", o->rate, "speed: 1 as recorded, 2 twice as fast, 0 as fast as possible");
  r->add_flag("--loop", o->loop, "start again at the end, until SIGINT/SIGTERM");
  r->add_option("--domain", o->domain, "DDS domain id")->check(CLI::Range(0, 232));
  add_discovery_server_option(r);
  r->add_option(
      "--security", o->security,
      "DDS Security: join a secured graph as the operator identity of this folder, which may "
      "publish (scripts/make-certs DIR)");
  r->add_flag("--lockstep", o->lockstep,
              "take a lockstep simulator's place: graph time from the recorded ClockTicks, and "
              "after each image "
              "wait for the graph's answers (as many as recorded)");
  r->add_option("--answers", o->answers,
                "lockstep: the topic of the answers (default: the recorded JointCommand topic)");
  r->add_option(
       "--gate", o->gates,
       "lockstep: topics after whose samples to wait for answers (default: the stereo ones)")
      ->allow_extra_args(false);
  r->add_option("--answer-timeout", o->answer_timeout_s,
                "lockstep: seconds to wait for an image's answers")
      ->check(CLI::PositiveNumber);
  r->add_option("--wait", o->wait_s, "seconds to wait for the graph's readers before publishing")
      ->check(CLI::NonNegativeNumber);
  r->callback([o] { finish([&] { return replay(*o); }); });
}

}  // namespace fovea::cli
