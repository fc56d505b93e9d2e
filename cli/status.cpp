// fovea status: the components running on a DDS domain, from their ComponentStatus samples on
// fovea/status (transient-local, so a monitor that joins late still sees every component). Read
// through the runtime's observation API and decoded by the type's description.
#include <chrono>
#include <cstdio>
#include <iomanip>
#include <iostream>
#include <map>
#include <mutex>
#include <thread>

#include "commands.hpp"
#include "fovea/msg/messages.hpp"
#include "fovea/observe.hpp"

namespace fovea::cli {
namespace {

const char* state_name(std::uint8_t s) {
  switch (s) {
    case msg::STATE_UNCONFIGURED: return "unconfigured";
    case msg::STATE_INACTIVE: return "inactive";
    case msg::STATE_ACTIVE: return "active";
    case msg::STATE_FINALIZED: return "finalized";
    default: return "error";
  }
}

}  // namespace

int show_status(int domain, double for_s, const std::string& topic_namespace,
                const std::string& security) {
  const std::string topic = (topic_namespace.empty() ? "" : topic_namespace + "/") + "fovea/status";
  const std::string type(msg::MessageTraits<msg::ComponentStatus>::name);
  std::mutex mutex;
  std::map<std::string, nlohmann::json> latest;  // by graph/process/component
  try {
    const auto description = observe::describe_fovea_type(type);
    if (!description) throw std::runtime_error("no TypeObject registered for " + type);
    observe::Observer observer({.domain = domain, .name = "fovea/status", .profiles_file = "", .discovery_server = ""},
                              observe::ObserverSecurity(security));
    // The status writers offer transient-local durability: the reader asks for it once they are
    // known, so it also gets the samples published before it joined.
    const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(std::min(for_s, 1.0));
    while (std::chrono::steady_clock::now() < until) {
      bool found = false;
      for (const auto& t : observer.topics()) found = found || (t.name == topic && !t.writers.empty());
      if (found) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    auto reader = observer.subscribe(topic, type, {.reliable = true, .depth = 1},
                                     [&](const observe::Sample& s) {
                                       nlohmann::json j;
                                       try {
                                         j = description->to_json(s.cdr);
                                       } catch (const std::exception&) {
                                         return;
                                       }
                                       const std::string key = j["graph_name"].get<std::string>() + "/" +
                                                               j["process_name"].get<std::string>() + "/" +
                                                               j["component_name"].get<std::string>();
                                       std::lock_guard lock(mutex);
                                       latest[key] = std::move(j);
                                     });
    std::this_thread::sleep_for(std::chrono::duration<double>(for_s));
    reader.reset();
  } catch (const std::exception& e) {
    std::cerr << "fovea status: " << e.what() << "\n";
    return 1;
  }
  std::lock_guard lock(mutex);
  if (latest.empty()) {
    std::cout << "no fovea component published its status on domain " << domain
              << (topic_namespace.empty() ? "" : " in namespace '" + topic_namespace + "' (" + topic + ")") << " within "
              << for_s << " s\n";
    return 0;
  }
  std::cout << std::left << std::setw(34) << "graph/process/component" << std::setw(22) << "plug-in"
            << std::setw(9) << "state" << std::right << std::setw(10) << "received" << std::setw(10)
            << "published" << std::setw(9) << "dropped" << std::setw(9) << "skipped" << std::setw(8)
            << "errors" << std::setw(12) << "median_us" << std::setw(10) << "p99_us"
            << "  last error\n";
  for (const auto& [key, s] : latest) {
    std::cout << std::left << std::setw(34) << key << std::setw(22)
              << s["plugin_name"].get<std::string>() << std::setw(9)
              << state_name(s["state"].get<std::uint8_t>()) << std::right << std::setw(10)
              << s["received"].get<std::uint64_t>() << std::setw(10)
              << s["published"].get<std::uint64_t>() << std::setw(9)
              << s["dropped"].get<std::uint64_t>() << std::setw(9)
              << s["skipped"].get<std::uint64_t>() << std::setw(8)
              << s["errors"].get<std::uint64_t>() << std::setw(12) << std::fixed
              << std::setprecision(1) << s["latency_median_us"].get<double>() << std::setw(10)
              << s["latency_p99_us"].get<double>() << "  " << s["last_error"].get<std::string>()
              << "\n";
  }
  return 0;
}

}  // namespace fovea::cli
