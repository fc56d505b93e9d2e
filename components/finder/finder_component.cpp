// finder: the whole-pair target search (finder.hpp) on ports. A searched StereoImage is answered
// with one TargetCandidate stamped like it (valid = false when nothing qualified); a pair that is
// not searched is answered with nothing. With search = lost the pairs are searched only while the
// tracking scheme has lost its target: no valid TargetEstimate among its last lost_frames, or none
// yet. The search costs a few ms, so every_frames spaces searches out.
#include <chrono>
#include <optional>
#include <string>

#include "common/stereo_io.hpp"
#include "finder/candidate_io.hpp"
#include "finder/finder.hpp"
#include "fovea/component.hpp"

namespace fovea::finder {

class FinderComponent : public Component {
 public:
  static void declare(Declaration& d) {
    const Config c;
    d.doc(
        "Finds the nearest large textured object in a whole stereo pair: where acquisition and "
        "re-acquisition should saccade to");
    d.input<msg::StereoImage>("stereo", "stereo pair, BGR8 or MONO8, the eyes verged or not");
    d.input<msg::TargetEstimate>(
        "target", "the tracking scheme's own estimate (does not trigger): search = lost reads it",
        false);
    d.output<msg::TargetCandidate>(
        "candidate",
        "the best region of one disparity: centre in the left image (px from the image centre, x "
        "right, y down), disparity x_left - x_right (px, positive nearer than fixation), area "
        "(px^2), bounding box, confidence = share of the box matched; valid = false when none "
        "qualified; stamp of the pair");
    d.param<std::string>("search")
        .default_value("lost")
        .choices({"lost", "always"})
        .doc(
            "lost: only while the target has not been valid in the last lost_frames estimates "
            "(or none came yet); always: every pair (every_frames apart)");
    d.param<int>("lost_frames")
        .default_value(5)
        .unit("estimates")
        .range(1, 1000)
        .doc("invalid target estimates in a row after which the target counts as lost");
    d.param<int>("every_frames")
        .default_value(1)
        .unit("pairs")
        .range(1, 1000)
        .doc("search at most one pair in this many");
    d.param<int>("downscale")
        .default_value(c.downscale)
        .range(1, 8)
        .doc("full-resolution px per px of the disparity map");
    d.param<int>("min_disparity_px")
        .default_value(c.min_disparity_px)
        .unit("px")
        .range(-512, 511)
        .doc("farthest disparity searched, full resolution (negative: beyond fixation)");
    d.param<int>("max_disparity_px")
        .default_value(c.max_disparity_px)
        .unit("px")
        .range(-511, 512)
        .doc("nearest disparity searched, full resolution; greater than min_disparity_px");
    d.param<int>("block_px")
        .default_value(c.block_px)
        .unit("px")
        .range(3, 31)
        .doc("block matching window side at the map's resolution, odd");
    d.param<double>("min_texture")
        .default_value(c.min_texture)
        .range(0, 31)
        .doc("mean |x-gradient| (clamped Sobel, 0..31) a block needs to be matched");
    d.param<int>("uniqueness_percent")
        .default_value(c.uniqueness_percent)
        .unit("%")
        .range(0, 100)
        .doc("a match must beat every other disparity's cost by this margin");
    d.param<int>("lr_tolerance_px")
        .default_value(c.lr_tolerance_px)
        .unit("px")
        .range(0, 8)
        .doc("left-right check: the right view's best match must point back within this (map px)");
    d.param<double>("min_area_px")
        .default_value(c.min_area_px)
        .unit("px^2")
        .range(1, 1e7)
        .doc("smallest region that can be a candidate, full-resolution pixels matched");
    d.param<double>("disparity_tolerance_px")
        .default_value(c.disparity_tolerance_px)
        .unit("px")
        .range(0.25, 64)
        .doc("neighbouring pixels whose disparities differ by at most this are one region");
    d.param<double>("tie_disparity_px")
        .default_value(c.tie_disparity_px)
        .unit("px")
        .range(0.25, 64)
        .doc("disparity step within which the larger region ranks first");
    d.param<double>("max_extent_fraction")
        .default_value(c.max_extent_fraction)
        .range(0.01, 1)
        .doc(
            "a region whose bounding box covers this share of the image is background, unless "
            "what is matched around it lies min_relief_px farther (an object filling the view)");
    d.param<double>("min_relief_px")
        .default_value(c.min_relief_px)
        .unit("px")
        .range(0, 256)
        .doc("how much nearer than the matched pixels around it a candidate must be");
    d.param<double>("min_edge_width_px")
        .default_value(c.min_edge_width_px)
        .unit("px")
        .range(0, 1024)
        .doc(
            "a region at an edge of either eye's image narrower than this across it is a sliver "
            "the edge cuts, not a candidate; 0 = none");
  }

  void configure(Context& ctx) override {
    stereo_ = ctx.input<msg::StereoImage>("stereo");
    target_ = ctx.input<msg::TargetEstimate>("target");
    out_ = ctx.output<msg::TargetCandidate>("candidate");
    Config c;
    c.downscale = ctx.param<int>("downscale");
    c.min_disparity_px = ctx.param<int>("min_disparity_px");
    c.max_disparity_px = ctx.param<int>("max_disparity_px");
    c.block_px = ctx.param<int>("block_px");
    c.min_texture = ctx.param<double>("min_texture");
    c.lr_tolerance_px = ctx.param<int>("lr_tolerance_px");
    c.uniqueness_percent = ctx.param<int>("uniqueness_percent");
    c.min_area_px = ctx.param<double>("min_area_px");
    c.disparity_tolerance_px = ctx.param<double>("disparity_tolerance_px");
    c.tie_disparity_px = ctx.param<double>("tie_disparity_px");
    c.max_extent_fraction = ctx.param<double>("max_extent_fraction");
    c.min_relief_px = ctx.param<double>("min_relief_px");
    c.min_edge_width_px = ctx.param<double>("min_edge_width_px");
    finder_.emplace(c);  // throws naming a bad parameter (max <= min, an even block)
    always_ = ctx.param<std::string>("search") == "always";
    lost_frames_ = ctx.param<int>("lost_frames");
    every_frames_ = ctx.param<int>("every_frames");
    pairs_since_search_ = every_frames_;  // the first pair is due
    const std::string prefix(ctx.name());
    searches_metric_ = ctx.metric(prefix + "_searches");
    found_metric_ = ctx.metric(prefix + "_found");
    search_us_metric_ = ctx.metric(prefix + "_search_us");
    rejected_metric_ = ctx.metric(prefix + "_rejected_frames");
    disparity_metric_ = ctx.metric(prefix + "_disparity_px");
  }

  void step(const Trigger&) override {
    // Every estimate in order: loss is a run of invalid ones, and none may be skipped.
    while (auto t = target_.take()) {
      estimates_seen_ = true;
      invalid_run_ = t->valid() ? 0 : invalid_run_ + 1;
    }
    // The newest pair only: where the target is now is what a saccade needs.
    auto image = stereo_.take_latest();
    if (!image) return;
    const bool lost = !estimates_seen_ || invalid_run_ >= lost_frames_;
    const bool due = pairs_since_search_ + 1 >= every_frames_;
    if (!(always_ || lost) || !due) {
      ++pairs_since_search_;
      return;
    }
    cv::Mat left, right;
    if (!components::stereo_views(*image, left, right)) {
      rejected_metric_.set(static_cast<double>(++rejected_));
      return;
    }
    const auto t0 = std::chrono::steady_clock::now();
    const Result r = finder_->find(left, right);
    const auto t1 = std::chrono::steady_clock::now();
    if (!image.still_valid()) return;  // overwritten while read: the result may be torn
    if (!r.accepted) {
      rejected_metric_.set(static_cast<double>(++rejected_));
      return;
    }
    pairs_since_search_ = 0;
    msg::TargetCandidate c;
    fill_candidate(c, image->hdr(), r);
    out_.publish(c);
    searches_metric_.set(static_cast<double>(++searches_));
    if (r.found) {
      found_metric_.set(static_cast<double>(++found_));
      disparity_metric_.set(r.best.disparity_px);
    }
    search_us_metric_.set(std::chrono::duration<double, std::micro>(t1 - t0).count());
  }

 private:
  Input<msg::StereoImage> stereo_;
  Input<msg::TargetEstimate> target_;
  Output<msg::TargetCandidate> out_;
  std::optional<Finder> finder_;
  bool always_ = false;
  int lost_frames_ = 5, every_frames_ = 1, pairs_since_search_ = 0;
  bool estimates_seen_ = false;
  int invalid_run_ = 0;
  std::uint64_t searches_ = 0, found_ = 0, rejected_ = 0;
  Metric searches_metric_, found_metric_, search_us_metric_, rejected_metric_, disparity_metric_;
};

}  // namespace fovea::finder

FOVEA_COMPONENT(fovea::finder::FinderComponent, "finder")
