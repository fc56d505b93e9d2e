#include "fovea/msg/type_support.hpp"

#include "fovea/msg/commonPubSubTypes.h"
#include "fovea/msg/controlPubSubTypes.h"
#include "fovea/msg/imagePubSubTypes.h"
#include "fovea/msg/messages.hpp"
#include "fovea/msg/simPubSubTypes.h"
#include "fovea/msg/systemPubSubTypes.h"
#include "fovea/msg/visionPubSubTypes.h"
#include "fovea/msg/commonTypeObject.h"
#include "fovea/msg/controlTypeObject.h"
#include "fovea/msg/imageTypeObject.h"
#include "fovea/msg/simTypeObject.h"
#include "fovea/msg/systemTypeObject.h"
#include "fovea/msg/visionTypeObject.h"

#include <mutex>

namespace fovea::msg {

// The complete and minimal TypeObjects of every message, in Fast DDS's factory, before any writer
// or reader exists: endpoints announce them in discovery (their type information is filled from
// the factory), so tools learn the types from the wire. The generated data classes register them
// only in their constructors, which a loaned sample never runs.
void register_type_objects() {
  static std::once_flag once;
  std::call_once(once, [] {
    registercommonTypes();
    registerimageTypes();
    registervisionTypes();
    registercontrolTypes();
    registersystemTypes();
    registersimTypes();
  });
}

std::unique_ptr<eprosima::fastdds::dds::TopicDataType> make_type_support(std::string_view name) {
  register_type_objects();
  // Endpoints announce the complete TypeObject (PID_TYPE_OBJECT), not XTypes 1.3's type
  // information (PID_TYPE_INFORMATION): Cyclone DDS 0.10 refuses every endpoint whose discovery
  // data holds Fast DDS 2.9's type information ("pid 75 (TYPE_INFORMATION) invalid") and never
  // matches it (tests/cyclone), while the TypeObject gives fovea's tools the same description.
#define FOVEA_MESSAGE(T)                                  \
  if (name == MessageTraits<T>::name) {                   \
    auto support = std::make_unique<T##PubSubType>();     \
    support->auto_fill_type_information(false);           \
    support->auto_fill_type_object(true);                 \
    return support;                                       \
  }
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
