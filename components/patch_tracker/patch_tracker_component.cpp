// patch_tracker: the foveal patch tracker (patch_tracker.hpp) on ports. Each StereoImage is
// answered with one TargetEstimate stamped like it: where the patch the eyes fixated is now, in
// px from the image centre (the mean of both eyes), in the same form as the ZDF centroid's, so
// that tracker and lowpass read either. The template is taken from the first pair (the head is
// fixating what it is to track) and again after reacquire_frames pairs without a match.
#include <algorithm>
#include <optional>
#include <string>

#include "common/target_io.hpp"
#include "fovea/component.hpp"
#include "patch_tracker/patch_tracker.hpp"

namespace fovea::patch_tracker {

class PatchTrackerComponent : public Component {
 public:
  static void declare(Declaration& d) {
    const Config c;
    d.doc("Foveal patch tracker: where the patch fixated at acquisition is in each stereo pair");
    d.input<msg::StereoImage>("stereo", "stereo pair, BGR8 or MONO8");
    d.output<msg::TargetEstimate>(
        "target",
        "the patch's reference point (px from the image centre, x right, y down, mean of both "
        "eyes), azimuth and elevation (deg), area = the template's (0 when not found), "
        "confidence = match score; velocity fields 0");
    d.param<int>("patch_px")
        .default_value(c.patch_px)
        .unit("px")
        .range(16, 128)
        .doc("side of the square template taken around the image centre (a multiple of 4)");
    d.param<int>("search_px")
        .default_value(c.search_px)
        .unit("px")
        .range(4, 256)
        .doc("search radius around the last match");
    d.param<double>("min_score")
        .default_value(c.min_score)
        .range(-1, 1)
        .doc("normalised correlation below which an eye's match is invalid");
    d.param<int>("reacquire_frames")
        .default_value(c.reacquire_frames)
        .range(1, 1000)
        .doc("pairs without a valid match after which a new template is taken");
    d.param<double>("rescale_below")
        .default_value(c.rescale_below)
        .range(0, 1)
        .doc(
            "a match below this score also tries the template 4 px larger and smaller (0 = never)");
    d.param<double>("focal_length_px")
        .default_value(534)
        .unit("px")
        .range(1, 100000)
        .doc("focal length of the eye cameras: offsets to angles");
  }

  void configure(Context& ctx) override {
    in_ = ctx.input<msg::StereoImage>("stereo");
    out_ = ctx.output<msg::TargetEstimate>("target");
    Config c;
    c.patch_px = ctx.param<int>("patch_px");
    c.search_px = ctx.param<int>("search_px");
    c.min_score = ctx.param<double>("min_score");
    c.reacquire_frames = ctx.param<int>("reacquire_frames");
    c.rescale_below = ctx.param<double>("rescale_below");
    tracker_.emplace(c);  // throws naming a bad parameter (an odd patch_px)
    focal_length_px_ = ctx.param<double>("focal_length_px");
    patch_area_px_ = static_cast<double>(c.patch_px) * c.patch_px;
    const std::string prefix(ctx.name());
    valid_metric_ = ctx.metric(prefix + "_valid_frames");
    acquired_metric_ = ctx.metric(prefix + "_acquisitions");
    rescaled_metric_ = ctx.metric(prefix + "_rescalings");
    score_metric_ = ctx.metric(prefix + "_score");
    rejected_metric_ = ctx.metric(prefix + "_rejected_frames");
  }

  void step(const Trigger&) override {
    // The newest pair only: a pair left behind under load is stale for the controller, and the
    // search (±search_px around the last match) covers the motion of a skipped frame.
    if (auto image = in_.take_latest()) {
      const std::uint32_t w = image->width();
      const std::uint32_t h = image->height();
      const bool bgr = image->encoding() == msg::ENCODING_BGR8;
      const int cn = bgr ? 3 : 1;
      if ((!bgr && image->encoding() != msg::ENCODING_MONO8) || w == 0 || h == 0 ||
          static_cast<std::size_t>(w) * h * cn > image->left().size()) {
        rejected_metric_.set(static_cast<double>(++rejected_));
        return;
      }
      const int type = bgr ? CV_8UC3 : CV_8UC1;
      const cv::Mat left(static_cast<int>(h), static_cast<int>(w), type,
                         const_cast<std::uint8_t*>(image->left().data()));
      const cv::Mat right(static_cast<int>(h), static_cast<int>(w), type,
                          const_cast<std::uint8_t*>(image->right().data()));
      const Result r = tracker_->track(left, right);
      if (!image.still_valid()) {
        tracker_->reset();  // the pair was overwritten while read: the template may be torn
        return;
      }
      msg::TargetEstimate t;
      components::fill_target(t, image->hdr(), r.valid, r.x_px, r.y_px,
                              r.valid ? patch_area_px_ : 0.0, std::max(0.0, r.score),
                              focal_length_px_);
      out_.publish(t);
      if (r.valid) valid_metric_.set(static_cast<double>(++valid_));
      if (r.acquired) acquired_metric_.set(static_cast<double>(++acquisitions_));
      if (r.rescaled > 0) rescaled_metric_.set(static_cast<double>(++rescalings_));
      score_metric_.set(r.score);
    }
  }

 private:
  Input<msg::StereoImage> in_;
  Output<msg::TargetEstimate> out_;
  std::optional<PatchTracker> tracker_;
  double focal_length_px_ = 534.0;
  double patch_area_px_ = 0.0;
  std::uint64_t valid_ = 0, acquisitions_ = 0, rescalings_ = 0, rejected_ = 0;
  Metric valid_metric_, acquired_metric_, rescaled_metric_, score_metric_, rejected_metric_;
};

}  // namespace fovea::patch_tracker

FOVEA_COMPONENT(fovea::patch_tracker::PatchTrackerComponent, "patch_tracker")
