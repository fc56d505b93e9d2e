#pragma once
// Fast DDS type support for the fovea messages. Only the runtime includes this header.

#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include <fastdds/dds/topic/TopicDataType.hpp>

namespace fovea::msg {

/// A new Fast DDS type support object for the message named `name`, or nullptr if no message has
/// that name.
std::unique_ptr<eprosima::fastdds::dds::TopicDataType> make_type_support(std::string_view name);

/// Puts the complete and minimal TypeObjects of every message in Fast DDS's TypeObjectFactory, once
/// per process (later calls return at once). Call it before creating a participant: discovery
/// threads build DynamicTypes from remote endpoints' TypeObjects and the factory's entries while it
/// runs, and a registration under way at that moment gave them half-registered nested types (a
/// null DynamicType dereferenced in DynamicType::get_all_members: launch_test's 'steady' process,
/// killed by SIGSEGV at start-up in CI).
void register_type_objects();

/// The IDL names of every message type, in the order of messages.def.
const std::vector<std::string>& message_names();

}  // namespace fovea::msg
