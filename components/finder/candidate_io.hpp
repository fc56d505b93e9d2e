// A finder::Result as the TargetCandidate the finder plug-in and the patch tracker's search
// publish: the best candidate, stamped like the pair it was found in.
#pragma once

#include "finder/finder.hpp"
#include "fovea/component.hpp"

namespace fovea::finder {

inline void fill_candidate(msg::TargetCandidate& c, const msg::Header& pair,
                           const Result& r) noexcept {
  c.hdr() = pair;  // the pair's stamp, delivery and frame (seq: at publish)
  c.valid(r.found);
  c.x_px(static_cast<float>(r.best.x_px));
  c.y_px(static_cast<float>(r.best.y_px));
  c.disparity_px(static_cast<float>(r.best.disparity_px));
  c.area_px(static_cast<float>(r.best.area_px));
  c.width_px(static_cast<float>(r.best.width_px));
  c.height_px(static_cast<float>(r.best.height_px));
  c.confidence(static_cast<float>(r.best.confidence));
}

}  // namespace fovea::finder
