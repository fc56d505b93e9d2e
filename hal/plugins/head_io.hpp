#pragma once
// What the head plug-ins (sim_head, real_head) share: JointCommand to HeadMotors calls, HeadState
// to JointState, and camera frames written straight into a loaned StereoImage.

#include <cstring>
#include <stdexcept>
#include <string>

#include "fovea/component.hpp"
#include "fovea/hal/head_motors.hpp"
#include "fovea/hal/stereo_camera.hpp"

namespace fovea::hal::plugins {

struct CommandCounts {
  std::uint64_t applied = 0;
  std::uint64_t clamped = 0;
  std::uint64_t rejected = 0;
};

/// Applies the joints a command names (JOINT_* bits), position or velocity by its mode.
inline void apply_command(HeadMotors& motors, const msg::JointCommand& command, std::int64_t now_ns,
                          CommandCounts& counts) noexcept {
  const double values[kJointCount] = {command.pan(), command.tilt(), command.left_vergence(),
                                      command.right_vergence()};
  for (Joint joint : kAllJoints) {
    if ((command.joints() & (1u << index(joint))) == 0) continue;
    const double v = values[index(joint)];
    const CommandResult r = command.mode() == msg::MODE_VELOCITY ? motors.command_velocity(joint, v, now_ns)
                                                                 : motors.command_position(joint, v, now_ns);
    if (r == CommandResult::accepted) {
      ++counts.applied;
    } else if (r == CommandResult::clamped) {
      ++counts.applied;
      ++counts.clamped;
    } else {
      ++counts.rejected;
    }
  }
}

inline void fill_joint_state(const HeadState& s, msg::JointState& out) noexcept {
  out.enabled(s.enabled);
  out.homed(s.homing == HomingState::homed);
  out.pan_deg(s.joints[index(Joint::pan)].position_deg);
  out.tilt_deg(s.joints[index(Joint::tilt)].position_deg);
  out.left_vergence_deg(s.joints[index(Joint::left_eye)].position_deg);
  out.right_vergence_deg(s.joints[index(Joint::right_eye)].position_deg);
  out.pan_deg_s(s.joints[index(Joint::pan)].velocity_deg_s);
  out.tilt_deg_s(s.joints[index(Joint::tilt)].velocity_deg_s);
  out.left_vergence_deg_s(s.joints[index(Joint::left_eye)].velocity_deg_s);
  out.right_vergence_deg_s(s.joints[index(Joint::right_eye)].velocity_deg_s);
}

/// Throws std::invalid_argument when frames of `info` do not fit a StereoImage.
inline void check_fits(const StereoCameraInfo& info) {
  const std::size_t bytes = static_cast<std::size_t>(info.width_px) * info.height_px * 3;
  if (info.cv_type != CV_8UC3 || bytes > msg::StereoImage().left().size()) {
    throw std::invalid_argument("camera frames of " + std::to_string(info.width_px) + "x" +
                                std::to_string(info.height_px) +
                                " BGR8 do not fit a StereoImage (at most 640x480 BGR8)");
  }
}

/// Points `frame`'s images at the loan's memory, so the camera writes each pixel once, in place.
inline void wrap_loan(msg::StereoImage& image, const StereoCameraInfo& info, StereoFrame& frame) noexcept {
  image.width(static_cast<std::uint32_t>(info.width_px));
  image.height(static_cast<std::uint32_t>(info.height_px));
  image.encoding(msg::ENCODING_BGR8);
  frame.left = cv::Mat(info.height_px, info.width_px, CV_8UC3, image.left().data());
  frame.right = cv::Mat(info.height_px, info.width_px, CV_8UC3, image.right().data());
}

inline void set_frame_id(msg::Header& header, const char* id) noexcept {
  std::strncpy(header.frame_id().data(), id, header.frame_id().size() - 1);
}

}  // namespace fovea::hal::plugins
