// A TargetEstimate as the target finders (centroid, patch_tracker) publish it: where the target
// is in px from the image centre, the angles that makes with the optical axis, and how sure the
// finder is, stamped like the sample it came from so that latency is traced end to end.
#pragma once

#include <cmath>
#include <numbers>

#include "fovea/component.hpp"

namespace fovea::components {

/// Fills `t` for a target at (x_px, y_px) from the image centre (x right, y down):
/// azimuth = atan(x/f), elevation = −atan(y/f) (up positive); velocity fields 0 (optical_flow
/// measures them); header (stamp, frame id) copied from `source`.
inline void fill_target(msg::TargetEstimate& t, const msg::Header& source, bool valid, double x_px,
                        double y_px, double area_px, double confidence,
                        double focal_length_px) noexcept {
  constexpr double kDeg = 180.0 / std::numbers::pi;
  t.hdr().stamp_ns(source.stamp_ns());
  t.hdr().delivered_ns(source.delivered_ns());

  t.hdr().frame_id(source.frame_id());
  t.valid(valid);
  t.centroid_x_px(static_cast<float>(x_px));
  t.centroid_y_px(static_cast<float>(y_px));
  t.azimuth_deg(static_cast<float>(std::atan(x_px / focal_length_px) * kDeg));
  t.elevation_deg(static_cast<float>(-std::atan(y_px / focal_length_px) * kDeg));
  t.velocity_x_px_s(0.0f);
  t.velocity_y_px_s(0.0f);
  t.area_px(static_cast<float>(area_px));
  t.confidence(static_cast<float>(confidence));
}

}  // namespace fovea::components
