#pragma once
// fovea topics / echo / hz / view: the topic tools, on the runtime's observation API
// (fovea/observe.hpp). Every one takes --domain N.

#include <chrono>
#include <functional>
#include <optional>
#include <string>

#include "fovea/observe.hpp"

namespace CLI {
class App;
}

namespace fovea::cli {

/// Adds `topics`, `echo`, `hz` and `view` to `app`. They run from CLI11 callbacks and end the
/// parse with their exit code: 0, 1 when the domain does not give what was asked (no such topic,
/// no sample in time), 2 for bad arguments.
void add_topic_commands(CLI::App& app);

namespace topic_tools {

/// Waits up to `wait_s` for `topic` to be discovered with a writer; nullopt when it was not.
std::optional<observe::TopicInfo> wait_for_topic(const observe::Observer& observer,
                                                 const std::string& topic, double wait_s);
/// "no topic 'x' on domain N within S s (seen: a, b)": the error when a topic is not found.
std::string missing_topic(const observe::Observer& observer, const std::string& topic, int domain,
                          double wait_s);
/// Waits until `done` or SIGINT/SIGTERM (blocked by the caller beforehand) or `limit_s` (< 0:
/// none) has passed; true when `done` ended the wait.
bool wait_until(const std::function<bool()>& done, double limit_s);


int topics(int domain, double wait_s, bool json, const std::string& security);
int echo(int domain, const std::string& topic, long count, double wait_s,
         std::size_t summarise_over, const std::string& security);
int hz(int domain, const std::string& topic, double for_s, double wait_s, bool json,
       const std::string& security);
int view(int domain, const std::string& topic, const std::string& out, bool blend,
         const std::string& over, double wait_s, const std::string& security);

}  // namespace topic_tools
}  // namespace fovea::cli
