// patch_tracker: the foveal patch tracker (patch_tracker.hpp) on ports. Each StereoImage is
// answered with one TargetEstimate stamped like it: where the patch the eyes fixated is now, in
// px from the image centre (the mean of both eyes), in the same form as the ZDF centroid's, so
// that tracker and lowpass read either. The template is taken from the first pair (the head is
// fixating what it is to track) and again once a lost target is forgotten (forget_frames).
//
// With joint_state connected, each pair is combined with the joints of its own stamp (sim_head and
// real heads publish them at the exposure): the search starts where the head's own motion since the
// last match has moved the patch, so a saccade does not lose it. A pair waits for its joint state
// (it is held, newest only) until that arrives or a newer one shows it will not.
//
// Without a template (acquire = finder: at the start; always after reacquire_frames pairs without a
// match) each pair is searched whole for the nearest large textured object (components/finder,
// the acquisition policy), and the templates are taken where it is in each eye, at its size; each
// search is also published on `candidate`. The head need not start fixated, and a lost target is
// looked for again instead of replaced by whatever the eyes happen to look at. While a lost target
// is not yet forgotten (forget_frames), a candidate that looks like it is taken first; the policy's
// first only when none does. A target missed but not yet lost is looked for at the candidates of
// a search of each pair, from the first it is missed in (none taken that does not look like it):
// one that stepped nearer than its template can be matched at is found there at once. A template
// seeded on a candidate the image's edge cuts is seeded again on the same object once the saccade
// has landed and the object is in view (acquire_at, reseed_once_landed).
#include <algorithm>
#include <cmath>
#include <optional>
#include <string>

#include "common/joint_history.hpp"
#include "common/stereo_io.hpp"
#include "common/target_io.hpp"
#include "finder/candidate_io.hpp"
#include "finder/finder.hpp"
#include "fovea/component.hpp"
#include "patch_tracker/patch_tracker.hpp"

namespace fovea::patch_tracker {

class PatchTrackerComponent : public Component {
 public:
  static void declare(Declaration& d) {
    const Config c;
    d.doc("Foveal patch tracker: where the patch fixated at acquisition is in each stereo pair");
    d.input<msg::StereoImage>("stereo", "stereo pair, BGR8 or MONO8");
    d.input<msg::JointState>(
        "joint_state",
        "the head's joints, paired with each pair by stamp (optional: predicts the "
        "patch's image motion from the head's)");
    d.output<msg::TargetEstimate>(
        "target",
        "the patch's reference point (px from the image centre, x right, y down, mean of both "
        "eyes), azimuth and elevation (deg), area = the template's (0 when not found), "
        "confidence = match score; velocity fields 0");
    d.output<msg::TargetCandidate>(
        "candidate", "each search of a pair for a target, stamped like it (valid = found)");
    d.output<msg::Disparity>(
        "disparity",
        "the patch's disparity in each pair (METHOD_PATCH, x_left - x_right of its point; "
        "confidence = the weaker eye's score, 0 with disparity 0 unless both eyes matched), for "
        "vergence on the tracked object itself");
    d.param<std::string>("acquire")
        .default_value("centre")
        .choices({"centre", "finder"})
        .doc(
            "where a new template comes from: the image centre (the head fixates what it is to "
            "track), or the nearest large textured object a search of the pair finds");
    d.param<double>("template_fraction")
        .default_value(0.6)
        .range(0.1, 1)
        .doc(
            "a template seeded by a search: its side as a fraction of the object's smaller extent");
    d.param<double>("finder_min_area_px")
        .default_value(1000.0)
        .unit("px^2")
        .range(1, 1e7)
        .doc(
            "the search's smallest object, full-resolution px^2 (below the core's 1500: "
            "finder_min_size_m leaves out the small near cards that limit kept out)");
    d.param<double>("finder_min_edge_width_px")
        .default_value(finder::Config{}.min_edge_width_px)
        .unit("px")
        .range(0, 1024)
        .doc(
            "the search's narrowest object at an edge of either eye's image, across that edge: "
            "the blocks of a sliver the edge cuts straddle it, and can match another depth than "
            "its own; 0 = none");
    d.param<double>("finder_min_size_m")
        .default_value(0.08)
        .unit("m")
        .range(0, 10)
        .doc(
            "the search's smallest object across in space (needs joint_state and baseline_m): a "
            "4 cm card 0.64 m away passed the area limit, widened by block matching, and was "
            "taken for the target; 0 = none");
    d.param<double>("baseline_m")
        .default_value(0.2)
        .unit("m")
        .range(0.001, 10)
        .doc("between the eyes' optical centres (the simulated head's 0.2): sizes in metres");
    d.param<int>("finder_max_disparity_px")
        .default_value(224)
        .unit("px")
        .range(-511, 512)
        .doc(
            "the search's nearest disparity, px: a target at 0.6 m seen by eyes verged at 4 m is "
            "151 px nearer (the finder's own default, 128, missed it)");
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
        .doc(
            "pairs without a valid match (near its prediction nor anywhere) after which the "
            "target is lost: the pair is searched (the finder), and a candidate that looks like it "
            "is taken before the policy's first");
    d.param<int>("forget_frames")
        .default_value(c.forget_frames)
        .range(0, 1000)
        .doc(
            "pairs a lost target's templates are kept while searches find no candidate (the "
            "whole image is searched for it); a candidate that looks like it is taken first");
    d.param<bool>("redetect")
        .default_value(c.redetect)
        .doc("search the whole image for the template when it is not near its prediction");
    d.param<double>("max_row_disagreement_px")
        .default_value(c.max_row_disagreement_px)
        .unit("px")
        .range(0, 1000)
        .doc("a whole-image find must be on rows this close in both eyes");
    d.param<double>("redetect_min_score")
        .default_value(c.redetect_min_score)
        .range(-1, 1)
        .doc("a whole-image find needs this score in both eyes");
    d.param<double>("max_disparity_change_px")
        .default_value(c.max_disparity_change_px)
        .unit("px")
        .range(0, 10000)
        .doc("a whole-image find needs a disparity this close to the target's last one");
    d.param<double>("same_depth_disparity_px")
        .default_value(c.same_depth_disparity_px)
        .unit("px")
        .range(0, 10000)
        .doc(
            "a whole-image find this close to the last disparity (and on one row) needs only "
            "min_score");

    d.param<double>("confirm_score")
        .default_value(c.confirm_score)
        .range(0, 1)
        .doc(
            "a whole-image find at the target's last depth and size with one eye this sure and "
            "the other within 0.15 below min_score is the target (0 = never)");
    d.param<bool>("scale_with_depth")
        .default_value(c.scale_with_depth)
        .doc(
            "the template's size follows the target's distance, from the eyes' vergence and its "
            "disparity (needs joint_state)");
    d.param<bool>("perspective")
        .default_value(c.perspective)
        .doc(
            "warp the template for how an upright patch facing the eye looks where the target is "
            "predicted (off-axis it is stretched and turned; needs joint_state for the turn)");
    d.param<double>("rescale_below")
        .default_value(c.rescale_below)
        .range(0, 1)
        .doc(
            "a match below this score also tries the template 4 px larger and smaller (0 = never)");
    d.param<int>("recentre_every_frames")
        .default_value(c.recentre_every_frames)
        .range(0, 1000)
        .doc(
            "every this many pairs, measure the fixated object's extent at the patch's disparity "
            "and move the tracked point toward its centre (0 = never)");
    d.param<double>("recentre_rate_px")
        .default_value(c.recentre_rate_px)
        .unit("px")
        .range(0.01, 100)
        .doc(
            "the tracked point moves toward the object's centre a quarter of the way a pair, at "
            "most this far");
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
    c.forget_frames = ctx.param<int>("forget_frames");
    c.rescale_below = ctx.param<double>("rescale_below");
    c.recentre_every_frames = ctx.param<int>("recentre_every_frames");
    c.recentre_rate_px = ctx.param<double>("recentre_rate_px");
    c.redetect = ctx.param<bool>("redetect");
    c.max_row_disagreement_px = ctx.param<double>("max_row_disagreement_px");
    c.redetect_min_score = ctx.param<double>("redetect_min_score");
    c.max_disparity_change_px = ctx.param<double>("max_disparity_change_px");
    c.same_depth_disparity_px = ctx.param<double>("same_depth_disparity_px");
    c.confirm_score = ctx.param<double>("confirm_score");
    c.perspective = ctx.param<bool>("perspective");
    c.scale_with_depth = ctx.param<bool>("scale_with_depth");
    c.focal_length_px = ctx.param<double>("focal_length_px");
    first_at_centre_ = ctx.param<std::string>("acquire") == "centre";
    c.acquire_at_centre = false;  // this adapter decides where templates come from
    tracker_.emplace(c);          // throws naming a bad parameter (an odd patch_px)
    finder::Config fc;
    fc.min_area_px = ctx.param<double>("finder_min_area_px");
    fc.min_size_m = ctx.param<double>("finder_min_size_m");
    fc.min_edge_width_px = ctx.param<double>("finder_min_edge_width_px");
    baseline_m_ = ctx.param<double>("baseline_m");
    fc.max_disparity_px = ctx.param<int>("finder_max_disparity_px");

    finder_.emplace(fc);  // throws naming a bad parameter
    // The far finds' check asks only that the point be on an object, not the background: any
    // size (a 0.25 m card 2.8 m away whose photograph is mostly grass has 500 px² of texture).
    finder::Config vc = fc;
    vc.min_area_px = kVerifyMinAreaPx;
    vc.min_size_m = 0.0;
    verify_finder_.emplace(vc);
    // A far whole-image find is an object when a region of this pair's search, nearer than its
    // surround, holds it at its disparity (the search is made only then: a few times a run).
    tracker_->set_verifier([this](cv::Point2d at, double disparity_px) {
      if (pair_.left == nullptr) return true;
      const finder::Result f = find_with(*verify_finder_, *pair_.left, *pair_.right, pair_.gaze);
      for (std::size_t k = 0; k < f.count; ++k) {
        const finder::Candidate& c = f.candidates[k];
        if (holds(c, at.x, at.y) && std::abs(disparity_px - c.disparity_px) <= kVerifyDisparityPx) {
          return true;
        }
      }
      verify_rejected_metric_.set(static_cast<double>(++verify_rejected_));
      return false;
    });
    patch_px_ = c.patch_px;
    joints_in_ = ctx.input<msg::JointState>("joint_state");
    candidate_out_ = ctx.output<msg::TargetCandidate>("candidate");
    disparity_out_ = ctx.output<msg::Disparity>("disparity");
    template_fraction_ = ctx.param<double>("template_fraction");
    focal_length_px_ = c.focal_length_px;
    patch_area_px_ = static_cast<double>(c.patch_px) * c.patch_px;
    const std::string prefix(ctx.name());
    valid_metric_ = ctx.metric(prefix + "_valid_frames");
    acquired_metric_ = ctx.metric(prefix + "_acquisitions");
    rescaled_metric_ = ctx.metric(prefix + "_rescalings");
    score_metric_ = ctx.metric(prefix + "_score");
    rejected_metric_ = ctx.metric(prefix + "_rejected_frames");
    redetected_metric_ = ctx.metric(prefix + "_redetections");
    unpaired_metric_ = ctx.metric(prefix + "_unpaired_frames");
    searches_metric_ = ctx.metric(prefix + "_searches");
    verify_rejected_metric_ = ctx.metric(prefix + "_far_finds_rejected");
  }

  void step(const Trigger&) override {
    joints_.drain(joints_in_);
    // The newest pair only: a pair left behind under load is stale for the controller, and the
    // search (±search_px around the prediction, then the whole image) covers a skipped frame.
    if (auto image = in_.take_latest()) held_ = std::move(image);
    if (!held_) return;
    const std::int64_t stamp_ns = held_->hdr().stamp_ns();
    if (joints_in_.connected() &&
        (joints_.empty() || joints_.latest().hdr().stamp_ns() < stamp_ns)) {
      return;  // its joint state is not in yet: a newer joint state or pair will run step again
    }
    Sample<msg::StereoImage> image = std::move(held_);
    cv::Mat left, right;
    if (!components::stereo_views(*image, left, right)) {
      rejected_metric_.set(static_cast<double>(++rejected_));
      return;
    }
    Gaze gaze;
    const Gaze* gaze_ptr = nullptr;
    msg::JointState j;
    if (const auto match = joints_.at_time(stamp_ns, j);
        match != components::JointHistory::Match::none) {
      if (match != components::JointHistory::Match::exact)
        unpaired_metric_.set(static_cast<double>(++unpaired_));
      gaze.left_azimuth_deg = j.pan_deg() + j.left_vergence_deg();
      gaze.right_azimuth_deg = j.pan_deg() + j.right_vergence_deg();
      gaze.elevation_deg = j.tilt_deg();
      gaze.pan_deg = j.pan_deg();
      gaze_ptr = &gaze;
    }
    pair_ = {&left, &right, gaze_ptr};
    Result r = tracker_->track(left, right, gaze_ptr);
    pair_ = {};
    if (!r.valid && (!tracker_->acquired() || tracker_->lost())) {
      if (first_at_centre_ && acquisitions_ == 0) {
        // The fixation point itself is what to track: not refined toward an object's centre.
        r = tracker_->acquire(left, right, Seed{0.0, 0.0, 0.0, 0.0, patch_px_, false}, gaze_ptr);
      } else {
        r = search(left, right, image->hdr(), gaze_ptr, true);
      }
    } else if (!r.valid && tracker_->missed() > 0) {
      // Missed, not yet lost: the search's candidates are tried at once, none taken that does not
      // look like the target (a target that stepped nearer than its template can be matched at
      // was otherwise fixated again only once lost, 0.4 s later, and by the policy).
      r = search(left, right, image->hdr(), gaze_ptr, false);
    } else if (r.valid && !r.acquired && cut_pairs_ > 0) {
      r = reseed_once_landed(left, right, image->hdr(), gaze_ptr, r);
    }
    if (!image.still_valid()) {
      tracker_->reset();  // the pair was overwritten while read: the template may be torn
      return;
    }
    msg::TargetEstimate t;
    components::fill_target(t, image->hdr(), r.valid, r.x_px, r.y_px,
                            r.valid ? patch_area_px_ : 0.0, std::max(0.0, r.score),
                            focal_length_px_);
    out_.publish(t);
    msg::Disparity d;
    d.hdr(image->hdr());
    d.method(msg::METHOD_PATCH);
    const bool both = std::isfinite(r.disparity_px);
    d.disparity_px(both ? static_cast<float>(r.disparity_px) : 0.0f);
    d.normalized(both ? static_cast<float>(r.disparity_px / left.cols) : 0.0f);
    d.confidence(both ? static_cast<float>(std::max(0.0, r.weaker_score)) : 0.0f);
    d.channel_count(0);
    disparity_out_.publish(d);
    if (r.valid) valid_metric_.set(static_cast<double>(++valid_));
    if (r.acquired) acquired_metric_.set(static_cast<double>(++acquisitions_));
    if (r.redetected) redetected_metric_.set(static_cast<double>(++redetections_));
    if (r.rescaled > 0) rescaled_metric_.set(static_cast<double>(++rescalings_));
    score_metric_.set(r.score);
  }

  void deactivate() override { held_.release(); }  // the loan goes back before the ports do

  // acquire = finder: the whole pair searched for the nearest large textured object; templates
  // taken where it is in each eye (the right eye's centre is the left's moved by its disparity).
  // A missed target is looked for first at each candidate; `policy` false: only that, no new
  // target taken.
  Result search(const cv::Mat& left, const cv::Mat& right, const msg::Header& hdr, const Gaze* gaze,
                bool policy) noexcept {
    const finder::Result f = find(left, right, hdr, gaze);
    if (!f.found) return {};
    if (tracker_->acquired() && tracker_->missed() > 0) {
      // The missed target's templates are still kept (forget_frames): a candidate that looks like
      // it at its depth is taken before the policy's first (the occluder that hid it, in front).
      for (std::size_t k = 0; k < f.count; ++k) {
        const finder::Candidate& c = f.candidates[k];
        const Result r = tracker_->reacquire(left, right, reacquire_seed(c), gaze);
        if (r.valid) return r;
      }
    }
    if (!policy) return {};
    reseeds_ = 0;
    return acquire_at(left, right, f.best, gaze);
  }

  // A template seeded at a candidate, as large as template_fraction of it. A candidate the image's
  // edge cuts (its box reaches the edge) is centred on the part in view, not on the object: the
  // head saccades there, and once it has landed the pair is searched again and the template
  // seeded anew on the same object, now in view (reseed_once_landed). Re-centring cannot move it
  // there: it never takes the tracked point off its template, and the object's centre is beyond
  // it (suite seed 15's 021: a baboon at 0.7 m, its lower half below the image at the start,
  // was tracked 5 deg above its centre for the whole run; never in the fovea).
  Result acquire_at(const cv::Mat& left, const cv::Mat& right, const finder::Candidate& c,
                    const Gaze* gaze) noexcept {
    Seed seed = centred_on(c);
    const double side = template_fraction_ * std::min(c.width_px, c.height_px);
    seed.size_px = static_cast<int>(std::clamp(side, 16.0, 128.0));  // Seed's valid sides
    const Result r = tracker_->acquire(left, right, seed, gaze);
    cut_pairs_ = r.valid && reseeds_ < kMaxReseeds && cut_by_edge(c, left.size()) ? 1 : 0;
    return r;
  }

  // While a template seeded on a cut candidate is tracked: once the tracked point is within
  // kLandedPx of the image centre (the saccade has landed), the candidate of a new search whose
  // box holds the tracked point in the left eye, at its disparity, seeds the template again, when
  // its centre is more than kReseedPx away. The estimate then steps there, and the tracker makes
  // the corrective saccade. Given up after kSettlePairs pairs without landing.
  Result reseed_once_landed(const cv::Mat& left, const cv::Mat& right, const msg::Header& hdr,
                            const Gaze* gaze, const Result& r) noexcept {
    if (++cut_pairs_ > kSettlePairs) cut_pairs_ = 0;
    if (cut_pairs_ == 0 || std::hypot(r.x_px, r.y_px) > kLandedPx) return r;
    cut_pairs_ = 0;
    const finder::Result f = find(left, right, hdr, gaze);
    const bool both = std::isfinite(r.disparity_px);
    const double x = r.x_px + (both ? r.disparity_px / 2.0 : 0.0);  // the left eye's point
    for (std::size_t k = 0; k < f.count; ++k) {
      const finder::Candidate& c = f.candidates[k];
      if (!holds(c, x, r.y_px) ||
          (both && std::abs(c.disparity_px - r.disparity_px) > kReseedDisparityPx)) {
        continue;
      }
      if (std::hypot(c.x_px - x, c.y_px - r.y_px) <= kReseedPx) return r;
      ++reseeds_;
      const Result n = acquire_at(left, right, c, gaze);
      return n.valid ? n : r;
    }
    return r;
  }

  static bool cut_by_edge(const finder::Candidate& c, cv::Size image) noexcept {
    const double half_w = (image.width - 1) / 2.0 - kEdgePx,
                 half_h = (image.height - 1) / 2.0 - kEdgePx;
    return std::abs(c.x_px) + c.width_px / 2.0 >= half_w ||
           std::abs(c.y_px) + c.height_px / 2.0 >= half_h;
  }

  // `finder` on the pair. With the eyes' vergence known the pair is searched rectified
  // (finder::Eyes): verged eyes see the background at disparities beyond the fixed range, and
  // vertical disparity in the corners, whose false matches outranked the target (suite 030: the
  // head started verged at 14 deg and saccaded 25 deg to a corner of the background).
  finder::Result find_with(finder::Finder& finder, const cv::Mat& left, const cv::Mat& right,
                           const Gaze* gaze) const noexcept {
    return gaze ? finder.find(left, right,
                              finder::Eyes{gaze->left_azimuth_deg - gaze->right_azimuth_deg,
                                           focal_length_px_, baseline_m_})
                : finder.find(left, right);
  }

  // Whether a candidate's box holds the left image's point (x, y), px from the image centre.
  static bool holds(const finder::Candidate& c, double x, double y) noexcept {
    return std::abs(x - c.x_px) <= c.width_px / 2.0 && std::abs(y - c.y_px) <= c.height_px / 2.0;
  }

  finder::Result find(const cv::Mat& left, const cv::Mat& right, const msg::Header& hdr,
                      const Gaze* gaze) noexcept {
    const finder::Result f = find_with(*finder_, left, right, gaze);
    searches_metric_.set(static_cast<double>(++searches_));
    msg::TargetCandidate c;
    finder::fill_candidate(c, hdr, f);
    candidate_out_.publish(c);
    return f;
  }

 private:
  Input<msg::StereoImage> in_;
  Input<msg::JointState> joints_in_;
  components::JointHistory joints_;
  Sample<msg::StereoImage> held_;  // the newest pair, until its joint state is in
  Output<msg::TargetCandidate> candidate_out_;
  Output<msg::Disparity> disparity_out_;
  std::optional<finder::Finder> finder_;
  std::optional<finder::Finder> verify_finder_;  // far whole-image finds' check
  bool first_at_centre_ = true;
  int patch_px_ = 64;
  double template_fraction_ = 0.6;
  std::uint64_t searches_ = 0;
  Metric searches_metric_;
  Output<msg::TargetEstimate> out_;
  std::optional<PatchTracker> tracker_;
  double focal_length_px_ = 534.0;
  double baseline_m_ = 0.2;
  double patch_area_px_ = 0.0;
  std::uint64_t valid_ = 0, acquisitions_ = 0, rescalings_ = 0, rejected_ = 0;
  std::uint64_t redetections_ = 0, unpaired_ = 0;
  // A box within kEdgePx of the image's edge is cut by it; a template seeded on one is seeded again
  // at most kMaxReseeds times in a row, each once the head has landed within kLandedPx, given
  // kSettlePairs pairs to, and only when the object's centre is more than kReseedPx away.
  static constexpr double kEdgePx = 8.0, kLandedPx = 24.0, kReseedPx = 6.0;
  static constexpr double kReseedDisparityPx = 8.0;  // the candidate at the tracked point's depth
  static constexpr int kMaxReseeds = 3, kSettlePairs = 30;
  int cut_pairs_ = 0;  // pairs since a template was seeded on a cut candidate (0: none is)
  // The pair track() is given, for the verifier (valid during step's call of it).
  struct Pair {
    const cv::Mat* left = nullptr;
    const cv::Mat* right = nullptr;
    const Gaze* gaze = nullptr;
  } pair_;
  // A candidate holds a far find at its disparity to within this, px (a region's median, refined
  // at its centre; a slanted object's varies across it).
  static constexpr double kVerifyDisparityPx = 16.0;
  static constexpr double kVerifyMinAreaPx = 300.0;
  std::uint64_t verify_rejected_ = 0;
  Metric verify_rejected_metric_;
  int reseeds_ = 0;
  Metric valid_metric_, acquired_metric_, rescaled_metric_, score_metric_, rejected_metric_;
  Metric redetected_metric_, unpaired_metric_;
};

}  // namespace fovea::patch_tracker

FOVEA_COMPONENT(fovea::patch_tracker::PatchTrackerComponent, "patch_tracker")
