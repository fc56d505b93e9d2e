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

/// The IDL names of every message type, in the order of messages.def.
const std::vector<std::string>& message_names();

}  // namespace fovea::msg
