#include "fovea/hal/head_motors.hpp"
#include "fovea/hal/stereo_camera.hpp"

namespace fovea::hal {

std::string_view to_string(Joint joint) noexcept {
  switch (joint) {
    case Joint::pan:
      return "pan";
    case Joint::tilt:
      return "tilt";
    case Joint::left_eye:
      return "left_eye";
    case Joint::right_eye:
      return "right_eye";
  }
  return "unknown";
}

const char* to_string(HomingState state) noexcept {
  switch (state) {
    case HomingState::not_homed:
      return "not_homed";
    case HomingState::homing:
      return "homing";
    case HomingState::homed:
      return "homed";
    case HomingState::failed:
      return "failed";
  }
  return "unknown";
}

const char* to_string(CommandResult result) noexcept {
  switch (result) {
    case CommandResult::accepted:
      return "accepted";
    case CommandResult::clamped:
      return "clamped";
    case CommandResult::rejected_non_finite:
      return "rejected_non_finite";
    case CommandResult::rejected_disabled:
      return "rejected_disabled";
    case CommandResult::rejected_not_homed:
      return "rejected_not_homed";
  }
  return "unknown";
}

const char* to_string(CameraHealth health) noexcept {
  switch (health) {
    case CameraHealth::ok:
      return "ok";
    case CameraHealth::lost:
      return "lost";
    case CameraHealth::retrying:
      return "retrying";
  }
  return "unknown";
}

}  // namespace fovea::hal
