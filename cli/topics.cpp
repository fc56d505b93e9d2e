// fovea topics: every topic on a domain, its type and who publishes and subscribes to it (host,
// process, component), from DDS discovery. Also the topic tools' shared parts and their
// registration on the command line.
#include <signal.h>

#include <CLI/CLI.hpp>
#include <iomanip>
#include <iostream>
#include <thread>

#include "commands.hpp"
#include "topic_tools.hpp"

namespace fovea::cli {
namespace topic_tools {

using Clock = std::chrono::steady_clock;

std::optional<observe::TopicInfo> wait_for_topic(const observe::Observer& observer,
                                                 const std::string& topic, double wait_s) {
  std::optional<observe::TopicInfo> found;
  wait_until(
      [&] {
        for (auto& t : observer.topics()) {
          if (t.name == topic && !t.writers.empty()) found = t;
        }
        return found.has_value();
      },
      wait_s);
  return found;
}

std::string missing_topic(const observe::Observer& observer, const std::string& topic, int domain,
                          double wait_s) {
  std::string seen;
  for (const auto& t : observer.topics()) {
    if (t.writers.empty()) continue;
    seen += (seen.empty() ? "" : ", ") + t.name;
  }
  std::ostringstream out;
  out << "no publisher of topic '" << topic << "' on domain " << domain << " within " << wait_s
      << " s ("
      << (seen.empty() ? std::string("no topic is published there") : "published: " + seen) << ")";
  return out.str();
}

bool wait_until(const std::function<bool()>& done, double limit_s) {
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  const auto until = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                        std::chrono::duration<double>(limit_s));
  while (true) {
    if (done()) return true;
    if (limit_s >= 0 && Clock::now() >= until) return false;
    const timespec tick{0, 20'000'000};
    if (sigtimedwait(&signals, nullptr, &tick) > 0) return false;
  }
}

namespace {

nlohmann::json endpoint_json(const observe::Endpoint& e) {
  return {{"guid", e.guid},
          {"host", e.host},
          {"process", e.process},
          {"component", e.component},
          {"reliable", e.reliable}};
}

std::string who(const observe::Endpoint& e) {
  std::string s = e.host.empty() ? "?" : e.host;
  s += "  " + (e.process.empty() ? std::string("?") : e.process);
  if (!e.component.empty()) s += "  " + e.component;
  return s;
}

}  // namespace

int topics(int domain, double wait_s, bool json, const std::string& security) {
  block_shutdown_signals();
  observe::Observer observer({.domain = domain, .name = "fovea/topics", .profiles_file = "", .discovery_server = ""},
                            observe::ObserverSecurity(security));
  wait_until([] { return false; }, wait_s);  // discovery for the time asked
  const auto list = observer.topics();
  if (json) {
    nlohmann::json out = nlohmann::json::array();
    for (const auto& t : list) {
      nlohmann::json j = {
          {"name", t.name}, {"type", t.type}, {"described", t.description != nullptr}};
      j["writers"] = nlohmann::json::array();
      j["readers"] = nlohmann::json::array();
      for (const auto& e : t.writers) j["writers"].push_back(endpoint_json(e));
      for (const auto& e : t.readers) j["readers"].push_back(endpoint_json(e));
      out.push_back(j);
    }
    std::cout << out.dump(2) << "\n";
    return 0;
  }
  if (list.empty()) {
    std::cout << "no topic on domain " << domain << " within " << wait_s << " s\n";
    return 0;
  }
  for (const auto& t : list) {
    std::cout << t.name << "  [" << t.type << (t.description ? "" : ", no TypeObject") << "]\n";
    for (const auto& e : t.writers) std::cout << "  pub  " << who(e) << "\n";
    for (const auto& e : t.readers) std::cout << "  sub  " << who(e) << "\n";
  }
  return 0;
}

}  // namespace topic_tools

namespace {

// Ends the parse with the command's exit code (as the experiment commands do).
[[noreturn]] void finish(const char* name, const std::function<int()>& body) {
  int code = 0;
  try {
    code = body();
  } catch (const std::exception& e) {
    std::cerr << "fovea " << name << ": " << e.what() << "\n";
    code = 1;
  }
  throw CLI::RuntimeError(code);
}

}  // namespace

void add_topic_commands(CLI::App& app) {
  struct Options {
    int domain = 0;
    double wait_s = 2.0;
    bool json = false;
    std::string topic;
    long count = 0;
    double for_s = -1;
    std::size_t summarise_over = 64;
    std::string out;
    bool blend = false;
    std::string over;
    std::string security;
  };
  const auto o = std::make_shared<Options>();
  auto add_domain = [o](CLI::App* c) {
    c->add_option("--domain", o->domain, "DDS domain id")->check(CLI::Range(0, 232));
    add_discovery_server_option(c);
    c->add_option("--security", o->security,
                  "DDS Security: watch a secured graph as the monitor identity of this folder "
                  "(scripts/make-certs DIR)");
  };

  auto* t =
      app.add_subcommand("topics", "every topic on a DDS domain: type, publishers and subscribers");
  add_domain(t);
  t->add_option("--for", o->wait_s, "listen to discovery this long before printing (s, default 2)")
      ->check(CLI::PositiveNumber);
  t->add_flag("--json", o->json, "print JSON instead of text");
  t->callback([o] {
    finish("topics", [&] { return topic_tools::topics(o->domain, o->wait_s, o->json, o->security); });
  });

  auto* e = app.add_subcommand("echo", "one JSON line per sample of a topic (type from discovery)");
  add_domain(e);
  e->add_option("topic", o->topic, "topic name")->required();
  e->add_option("--count", o->count, "stop after this many samples (default: until SIGINT)")
      ->check(CLI::PositiveNumber);
  e->add_option("--wait", o->wait_s, "wait this long for the topic's publisher (s, default 5)")
      ->check(CLI::PositiveNumber);
  e->add_option("--summarise-over", o->summarise_over,
                "arrays of numbers longer than this print as {size, mean} (default 64)");
  e->callback([o, e] {
    const double wait = e->count("--wait") > 0 ? o->wait_s : 5.0;
    finish("echo", [&] {
      return topic_tools::echo(o->domain, o->topic, o->count, wait, o->summarise_over,
                              o->security);
    });
  });

  auto* h = app.add_subcommand("hz", "rate, jitter, bandwidth and lost samples of a topic");
  add_domain(h);
  h->add_option("topic", o->topic, "topic name")->required();
  h->add_option("--for", o->for_s,
                "measure this long, then print the totals (s; default: until SIGINT)")
      ->check(CLI::PositiveNumber);
  h->add_option("--wait", o->wait_s, "wait this long for the topic's publisher (s, default 5)")
      ->check(CLI::PositiveNumber);
  h->add_flag("--json", o->json, "print the totals as one JSON object, no progress lines");
  h->callback([o, h] {
    const double wait = h->count("--wait") > 0 ? o->wait_s : 5.0;
    finish("hz", [&] { return topic_tools::hz(o->domain, o->topic, o->for_s, wait, o->json, o->security); });
  });

  auto* v = app.add_subcommand("view", "one sample of an image topic as a PNG picture");
  add_domain(v);
  v->add_option("topic", o->topic,
                "topic of StereoImage, StereoImageHD, LogPolarStereoImage or LogPolarMask")
      ->required();
  v->add_option("--out", o->out, "PNG file to write")->required();
  v->add_flag("--blend", o->blend,
              "a stereo pair as the report's blended pair (both eyes averaged)");
  v->add_option("--over", o->over, "a mask: draw it over the left image of this StereoImage topic");
  v->add_option("--wait", o->wait_s,
                "wait this long for the topic's publisher and a sample (s, default 5)")
      ->check(CLI::PositiveNumber);
  v->callback([o, v] {
    const double wait = v->count("--wait") > 0 ? o->wait_s : 5.0;
    finish("view",
           [&] { return topic_tools::view(o->domain, o->topic, o->out, o->blend, o->over, wait,
                                     o->security); });
  });
}

}  // namespace fovea::cli
