#include "fovea/msg/type_support.hpp"

#include "fovea/msg/commonPubSubTypes.h"
#include "fovea/msg/controlPubSubTypes.h"
#include "fovea/msg/imagePubSubTypes.h"
#include "fovea/msg/messages.hpp"
#include "fovea/msg/simPubSubTypes.h"
#include "fovea/msg/systemPubSubTypes.h"
#include "fovea/msg/visionPubSubTypes.h"

namespace fovea::msg {

std::unique_ptr<eprosima::fastdds::dds::TopicDataType> make_type_support(std::string_view name) {
#define FOVEA_MESSAGE(T) \
  if (name == MessageTraits<T>::name) return std::make_unique<T##PubSubType>();
#include "fovea/msg/messages.def"
#undef FOVEA_MESSAGE
  return nullptr;
}

const std::vector<std::string>& message_names() {
  static const std::vector<std::string> names = {
#define FOVEA_MESSAGE(T) std::string(MessageTraits<T>::name),
#include "fovea/msg/messages.def"
#undef FOVEA_MESSAGE
  };
  return names;
}

}  // namespace fovea::msg
