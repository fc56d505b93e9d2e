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

#include <fastdds/dds/log/Log.hpp>

#include <mutex>
#include <regex>

namespace fovea::msg {

// Fast DDS 2.9's discovery threads build DynamicTypes from the TypeObjects of the endpoints they
// discover, and for a struct member marked @key (ComponentStatus's component_name, and Fast DDS's
// own statistics types) log "[DYN_TYPES Error] Error applying annotation to member. MemberId not
// found." every time: a bug of its @key handling in dynamic types, fixed upstream in 2024
// (eProsima/Fast-DDS PR 4694, backported to 2.10 and later, not to Debian's 2.9). Nothing fails:
// samples match and decode (fovea's tools use fovea's own descriptions of its types). Seen by users
// as an error in every multi-process run, it is dropped, and only it: every other entry passes.
void quiet_known_fastdds_errors() {
  eprosima::fastdds::dds::Log::SetErrorStringFilter(
      std::regex(R"(^(?!Error applying annotation to member\. MemberId not found\.$)[\s\S]*)"));
}

// The complete and minimal TypeObjects of every message, in Fast DDS's factory, before any writer
// or reader exists: endpoints announce them in discovery (their type information is filled from
// the factory), so tools learn the types from the wire. The generated data classes register them
// only in their constructors, which a loaned sample never runs.
void register_type_objects() {
  static std::once_flag once;
  std::call_once(once, [] {
    quiet_known_fastdds_errors();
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
