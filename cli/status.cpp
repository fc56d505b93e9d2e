// fovea status: the components running on a DDS domain, from their ComponentStatus samples on
// fovea/status (transient-local, so a monitor that joins late still sees every component).
#include <chrono>
#include <cstdio>
#include <iomanip>
#include <iostream>
#include <map>
#include <mutex>
#include <thread>

#include "commands.hpp"
#include "dds.hpp"
#include "fovea/msg/messages.hpp"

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

int show_status(int domain, double for_s) {
  std::mutex mutex;
  std::map<std::string, msg::ComponentStatus> latest;  // by graph/process/component
  dds::SessionOptions options;
  options.domain = domain;
  options.participant_name = "fovea/status";
  try {
    dds::Session session(options);
    std::unique_ptr<dds::ReaderPort> reader;
    reader = std::make_unique<dds::ReaderPort>(
        session, "fovea/status", std::string(msg::MessageTraits<msg::ComponentStatus>::name), "", 0, [&](int) {
          detail::SampleMeta meta;
          int slot = -1;
          while (const void* p = reader->take(false, meta, slot)) {
            const auto& s = *static_cast<const msg::ComponentStatus*>(p);
            const std::string key = std::string(s.graph_name().data()) + "/" + s.process_name().data() + "/" +
                                    s.component_name().data();
            {
              std::lock_guard lock(mutex);
              latest[key] = s;
            }
            reader->release(slot);
          }
        });
    reader->set_active(true);
    std::this_thread::sleep_for(std::chrono::duration<double>(for_s));
    reader->set_active(false);
    reader.reset();
  } catch (const std::exception& e) {
    std::cerr << "fovea status: " << e.what() << "\n";
    return 1;
  }
  std::lock_guard lock(mutex);
  if (latest.empty()) {
    std::cout << "no fovea component published its status on domain " << domain << " within " << for_s << " s\n";
    return 0;
  }
  std::cout << std::left << std::setw(34) << "graph/process/component" << std::setw(22) << "plug-in" << std::setw(9)
            << "state" << std::right << std::setw(10) << "received" << std::setw(10) << "published" << std::setw(9)
            << "dropped" << std::setw(8) << "errors" << std::setw(12) << "median_us" << std::setw(10) << "p99_us"
            << "  last error\n";
  for (const auto& [key, s] : latest) {
    std::cout << std::left << std::setw(34) << key << std::setw(22) << s.plugin_name().data() << std::setw(9)
              << state_name(s.state()) << std::right << std::setw(10) << s.received() << std::setw(10) << s.published()
              << std::setw(9) << s.dropped() << std::setw(8) << s.errors() << std::setw(12) << std::fixed
              << std::setprecision(1) << s.latency_median_us() << std::setw(10) << s.latency_p99_us() << "  "
              << s.last_error().data() << "\n";
  }
  return 0;
}

}  // namespace fovea::cli
