#include "centroid/guide.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>

namespace fovea::centroid {
namespace {

double distance_px(const TargetPx& a, const TargetPx& b) noexcept {
  return std::hypot(a.x_px - b.x_px, a.y_px - b.y_px);
}

}  // namespace

const char* to_string(Source source) noexcept {
  switch (source) {
    case Source::zdf:
      return "zdf";
    case Source::guide:
      return "guide";
    case Source::none:
      break;
  }
  return "none";
}

Guide::Guide(const GuideConfig& c) : config_(c) {
  if (!(c.agree_px > 0.0 && c.agree_px <= 1e4)) {  // also rejects NaN
    std::ostringstream s;
    s << "centroid::Guide: parameter 'agree_px' = " << c.agree_px << " is out of range (0, 1e4]";
    throw std::invalid_argument(s.str());
  }
  if (c.coast_frames < 0 || c.coast_frames > 1000) {
    throw std::invalid_argument("centroid::Guide: parameter 'coast_frames' = " +
                                std::to_string(c.coast_frames) + " is out of range [0, 1000]");
  }
}

void Guide::reset() noexcept {
  last_ = Source::none;
  last_published_ = {};
  coasted_ = 0;
}

Source Guide::choose(const TargetPx& zdf, const TargetPx& guide) noexcept {
  Source s = Source::none;
  if (guide.valid) {
    s = zdf.valid && distance_px(zdf, guide) <= config_.agree_px ? Source::zdf : Source::guide;
    coasted_ = 0;
  } else if (last_ == Source::zdf && zdf.valid && coasted_ < config_.coast_frames &&
             distance_px(zdf, last_published_) <= config_.agree_px) {
    s = Source::zdf;
    ++coasted_;
  }
  last_ = s;
  if (s == Source::zdf) last_published_ = zdf;
  if (s == Source::guide) last_published_ = guide;
  return s;
}

}  // namespace fovea::centroid
