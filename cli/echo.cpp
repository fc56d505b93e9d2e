// fovea echo TOPIC: one JSON line per sample, decoded by the type discovery announced (the
// TypeObject of the topic's writers), big arrays summarised.
#include <atomic>
#include <cstdio>
#include <iostream>
#include <mutex>

#include "commands.hpp"
#include "topic_tools.hpp"

namespace fovea::cli::topic_tools {

int echo(int domain, const std::string& topic, long count, double wait_s,
         std::size_t summarise_over, const std::string& security) {
  block_shutdown_signals();
  observe::Observer observer({.domain = domain, .name = "fovea/echo", .profiles_file = "", .discovery_server = ""},
                            observe::ObserverSecurity(security));
  const auto info = wait_for_topic(observer, topic, wait_s);
  if (!info) {
    std::cerr << "fovea echo: " << missing_topic(observer, topic, domain, wait_s) << "\n";
    return 1;
  }
  auto description = info->description;
  if (!description) {
    // The TypeObject may come with a later writer's announcement.
    wait_until(
        [&] {
          for (auto& t : observer.topics()) {
            if (t.name == topic && t.description) description = t.description;
          }
          return description != nullptr;
        },
        1.0);
  }
  if (!description) {
    std::cerr << "fovea echo: the publishers of '" << topic
              << "' announce no complete TypeObject for " << info->type
              << ": its samples cannot be decoded\n";
    return 1;
  }
  std::mutex mutex;
  std::atomic<long> printed{0};
  std::atomic<long> bad{0};
  std::string last_error;
  auto reader = observer.subscribe(
      topic, info->type, {.reliable = false, .depth = 4}, [&](const observe::Sample& s) {
        std::lock_guard lock(mutex);
        if (count > 0 && printed.load() >= count) return;
        try {
          const std::string line = description->to_json(s.cdr, summarise_over).dump() + "\n";
          std::fwrite(line.data(), 1, line.size(), stdout);
          std::fflush(stdout);
          printed.fetch_add(1);
        } catch (const std::exception& e) {
          bad.fetch_add(1);
          last_error = e.what();
        }
      });
  wait_until([&] { return count > 0 && printed.load() >= count; }, -1);
  reader.reset();
  if (bad.load() > 0) {
    std::cerr << "fovea echo: " << bad.load() << " sample(s) of '" << topic
              << "' did not decode: " << last_error << "\n";
    return 1;
  }
  return 0;
}

}  // namespace fovea::cli::topic_tools
