#include "fovea/msg/validate.hpp"

#include <cmath>
#include <cstdint>

namespace fovea::msg {
namespace {

bool finite(double v) { return std::isfinite(v); }
template <class... V>
bool all_finite(V... v) {
  return (finite(static_cast<double>(v)) && ...);
}

const char* check_stamp(const Header& hdr, std::int64_t now_ns) {
  if (now_ns > 0 && hdr.stamp_ns() > now_ns + kFutureStampToleranceNs) {
    return "hdr.stamp_ns is more than 1 s ahead of the reader's clock";
  }
  return nullptr;
}

// Pixels of a pair: width * height * channels of each eye must fit the fixed arrays.
template <class Image>
const char* check_pair(const Image& s) {
  if (s.encoding() != ENCODING_BGR8 && s.encoding() != ENCODING_MONO8) {
    return "encoding is not one of ENCODING_BGR8 (0), ENCODING_MONO8 (1)";
  }
  const std::uint64_t channels = s.encoding() == ENCODING_BGR8 ? 3 : 1;
  if (s.width() == 0 || s.height() == 0) return "width or height is 0";
  const std::uint64_t bytes = std::uint64_t{s.width()} * s.height() * channels;
  if (bytes > s.left().size()) {
    return "width * height * channels is larger than the image arrays (640x480 BGR8; HD 1920x1080)";
  }
  return nullptr;
}

const char* check_geometry(const RetinaGeometry& g, std::uint64_t channels,
                           std::uint64_t capacity) {
  if (std::uint64_t{g.rings()} * g.sectors() * channels > capacity) {
    return "geometry.rings * geometry.sectors * channels is larger than the cell arrays";
  }
  if (g.fovea_rings() > g.rings()) return "geometry.fovea_rings is larger than geometry.rings";
  if (!all_finite(g.center_x(), g.center_y(), g.rho_min_px(), g.log_factor())) {
    return "geometry has a NaN or infinite value";
  }
  return nullptr;
}

const char* check_fields(const ClockTick&) { return nullptr; }
const char* check_fields(const StereoImage& s) { return check_pair(s); }
const char* check_fields(const StereoImageHD& s) { return check_pair(s); }
const char* check_fields(const LogPolarStereoImage& s) {
  if (s.encoding() != ENCODING_BGR8 && s.encoding() != ENCODING_MONO8) {
    return "encoding is not one of ENCODING_BGR8 (0), ENCODING_MONO8 (1)";
  }
  return check_geometry(s.geometry(), s.encoding() == ENCODING_BGR8 ? 3 : 1, s.left().size());
}
const char* check_fields(const LogPolarMask& s) {
  if (const char* r = check_geometry(s.geometry(), 1, s.cells().size())) return r;
  if (s.marked_cells() > std::uint64_t{s.geometry().rings()} * s.geometry().sectors()) {
    return "marked_cells is larger than geometry.rings * geometry.sectors";
  }
  return nullptr;
}
const char* check_fields(const Disparity& s) {
  if (!all_finite(s.disparity_px(), s.normalized(), s.confidence())) {
    return "disparity_px, normalized or confidence is NaN or infinite";
  }
  if (s.channel_count() > s.channel_px().size()) return "channel_count is larger than 512";
  // A channel that was not scored has NaN in the curve (vision.idl); the sample is valid.
  for (std::uint32_t i = 0; i < s.channel_count(); ++i) {
    if (!std::isfinite(s.channel_px()[i])) return "channel_px has a NaN or infinite value";
    if (std::isinf(s.curve()[i])) return "curve has an infinite value";
  }
  return nullptr;
}
const char* check_fields(const TargetEstimate& s) {
  if (!all_finite(s.centroid_x_px(), s.centroid_y_px(), s.azimuth_deg(), s.elevation_deg(),
                  s.velocity_x_px_s(), s.velocity_y_px_s(), s.area_px(), s.confidence())) {
    return "a field of the target estimate is NaN or infinite";
  }
  return nullptr;
}
const char* check_fields(const TargetCandidate& s) {
  if (!all_finite(s.x_px(), s.y_px(), s.disparity_px(), s.area_px(), s.width_px(), s.height_px(),
                  s.confidence())) {
    return "a field of the target candidate is NaN or infinite";
  }
  return nullptr;
}
const char* check_fields(const ImageVelocity& s) {
  if (!all_finite(s.velocity_x_px_s(), s.velocity_y_px_s(), s.rms_residual(), s.eigen_ratio())) {
    return "a field of the image velocity is NaN or infinite";
  }
  return nullptr;
}
// Positions beyond a full turn are no joint's; within it the head's SafetyGuard clamps to its own
// limits (hal/core/safety.cpp).
const char* check_fields(const JointCommand& s) {
  if (s.mode() != MODE_POSITION && s.mode() != MODE_VELOCITY) {
    return "mode is not one of MODE_POSITION (0), MODE_VELOCITY (1)";
  }
  if ((s.joints() & ~JOINT_ALL) != 0) return "joints has bits other than JOINT_ALL (15)";
  if (!all_finite(s.pan(), s.tilt(), s.left_vergence(), s.right_vergence())) {
    return "pan, tilt, left_vergence or right_vergence is NaN or infinite";
  }
  if (s.mode() == MODE_POSITION &&
      (std::abs(s.pan()) > 360 || std::abs(s.tilt()) > 360 || std::abs(s.left_vergence()) > 360 ||
       std::abs(s.right_vergence()) > 360)) {
    return "a position is beyond +-360 deg";
  }
  return nullptr;
}
const char* check_fields(const JointState& s) {
  if (!all_finite(s.pan_deg(), s.tilt_deg(), s.left_vergence_deg(), s.right_vergence_deg(),
                  s.pan_deg_s(), s.tilt_deg_s(), s.left_vergence_deg_s(),
                  s.right_vergence_deg_s())) {
    return "a joint position or velocity is NaN or infinite";
  }
  return nullptr;
}
const char* check_fields(const ComponentStatus&) { return nullptr; }
const char* check_fields(const HeadGroundTruth& s) {
  if (!all_finite(s.target_azimuth_deg(), s.target_elevation_deg(), s.fixation_pan_deg(),
                  s.fixation_tilt_deg(), s.fixation_left_vergence_deg(),
                  s.fixation_right_vergence_deg())) {
    return "a target or fixation angle is NaN or infinite";
  }
  return nullptr;
}

}  // namespace

template <Message T>
const char* invalid_reason(const T& sample, std::int64_t now_ns) noexcept {
  if constexpr (requires { sample.hdr(); }) {
    if (const char* r = check_stamp(sample.hdr(), now_ns)) return r;
  }
  return check_fields(sample);
}

#define FOVEA_MESSAGE(T) template const char* invalid_reason<T>(const T&, std::int64_t) noexcept;
#include "fovea/msg/messages.def"
#undef FOVEA_MESSAGE

Validator validator_for(std::string_view type_name) noexcept {
#define FOVEA_MESSAGE(T)                                        \
  if (type_name == MessageTraits<T>::name) {                    \
    return [](const void* s, std::int64_t now_ns) noexcept {    \
      return invalid_reason(*static_cast<const T*>(s), now_ns); \
    };                                                          \
  }
#include "fovea/msg/messages.def"
#undef FOVEA_MESSAGE
  return nullptr;
}

}  // namespace fovea::msg
