#pragma once
// The fovea message types (generated from idl/ by fastddsgen) and their names, for components.
// This header knows nothing of Fast DDS: the generated data classes depend only on Fast CDR.

#include <string_view>

#include "fovea/msg/common.h"
#include "fovea/msg/control.h"
#include "fovea/msg/image.h"
#include "fovea/msg/sim.h"
#include "fovea/msg/system.h"
#include "fovea/msg/vision.h"

namespace fovea::msg {

/// MessageTraits<T>::name is the IDL name of a message type ("fovea::msg::StereoImage"); it is
/// defined only for types that may travel on a topic.
template <class T>
struct MessageTraits;

#define FOVEA_MESSAGE(T)                                           \
  template <>                                                      \
  struct MessageTraits<T> {                                        \
    static constexpr std::string_view name = "fovea::msg::" #T;    \
  };
#include "fovea/msg/messages.def"
#undef FOVEA_MESSAGE

template <class T>
concept Message = requires { MessageTraits<T>::name; };

}  // namespace fovea::msg
