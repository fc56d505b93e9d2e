// Foveal patch tracking: the appearance of what the eyes fixate, found again in each new pair.
#pragma once

#include <functional>
#include <limits>
#include <vector>

#include <opencv2/core.hpp>

#include "finder/finder.hpp"

namespace fovea::patch_tracker {

struct Config {
  int patch_px = 64;       ///< side of the square template around the image centre (4k)
  int search_px = 32;      ///< search radius around the predicted position, px (full resolution)
  double min_score = 0.7;  ///< normalised correlation below which an eye's match is invalid
  /// After this many pairs without a valid match (near the prediction nor anywhere in the image),
  /// the template is forgotten: the next pair is acquired afresh. 0.4 s at 30 Hz: longer than an
  /// occluder hides a target in issue 10's suite (0.3 s), so that a search does not take the
  /// occluder; at 30 a target that stepped from 2.6 to 1.1 m (scenario 003 of seed 10, 2.4 times
  /// larger and 60 px of disparity away) was fixated again only after 1.2 s.
  int reacquire_frames = 12;
  /// After reacquire_frames pairs without a match the target is lost (lost()), but not yet
  /// forgotten: for at most this many pairs more its templates are kept and the whole image is
  /// still searched for it, while a search of each pair may find it again at one of its candidates
  /// (reacquire()): patch_tracker's component takes a candidate that looks like the target before
  /// the acquisition policy's first, and that one only when none does. Seed 11's suite scenario
  /// 015 on the system clock: the target, approaching, was hidden by the nearer occluder crossing
  /// it; forgotten after 12 pairs, the nearest large textured object was the occluder, and the head
  /// followed it to the pan limit. Waiting out the whole time for a candidate that looks like it
  /// lost targets that the policy finds (scenario 003 of seed 10: a target that came six times
  /// nearer than its 36 px template can be matched at); so did waiting while the policy's first
  /// was nearer than the target and in front of it (an approaching target is that too).
  /// 0: forgotten at once.
  int forget_frames = 30;
  /// When the search near the prediction fails, search the whole image for the template (quarter
  /// resolution, then refined): a target that jumped, or that reappears after an occlusion, is
  /// found again instead of lost.
  bool redetect = true;
  /// A whole-image find must be seen by both eyes on rows this close, px: the same object, at one
  /// depth, not a look-alike in one eye.
  double max_row_disagreement_px = 8.0;
  /// A whole-image find needs this score in both eyes, above min_score: at 0.7 a look-alike in
  /// the background (generated scenario 012 of seed 10) was fixated for the rest of the run; at
  /// 0.8 targets that jumped off-axis (seen obliquely) were not found again (scenario 004).
  double redetect_min_score = 0.75;
  /// ... and a disparity (left x − right x) this close to the target's last one, px, moved by what
  /// the size found says of its depth step when the eyes' vergence is known (Gaze): f v (s - 1)
  /// for a target s times larger, v the vergence (rad). 2 m to 1.4 m is 21 px at the default
  /// head; 0.6 m to 1.3 m, 96 px, which the size's prediction takes to within 10. At another
  /// size than the template's, with the vergence known, the window is narrower (README: loss).
  double max_disparity_change_px = 48.0;
  /// A whole-image find at the target's last depth (disparity within this of the last one, px, and
  /// rows within a quarter of max_row_disagreement_px) needs only min_score: a target that jumped
  /// 9.5 deg off-axis at one depth (generated scenario 004 of seed 10) scored 0.749 in both eyes,
  /// 0.3 px from its last disparity, and was lost; a look-alike elsewhere in the scene is rarely at
  /// the target's depth to a few pixels in both eyes. 0: every find needs redetect_min_score.
  double same_depth_disparity_px = 6.0;
  /// A whole-image find at the target's last depth (as same_depth_disparity_px) with one eye at
  /// this score or better and the other within 0.15 below min_score (on rows within
  /// max_row_disagreement_px) is the target, and the weaker eye's template is taken again where it
  /// matched: off-axis, verged eyes see the target turned in the image, one eye more than the
  /// other (generated scenario 018 of seed 10: 14 deg away at 1 m, the left eye 0.93, the right
  /// 0.70 on a row 4.6 px lower; the target was lost for 0.4 s after each jump). 0: never.
  double confirm_score = 0.85;
  /// Focal length of the eyes, px: the head's own motion (Gaze) to image motion.
  double focal_length_px = 534.0;
  /// Without a seed, take the template around the image centre on the first pair and after a loss
  /// (the head is taken to fixate what it is to track). False: track() waits for acquire().
  bool acquire_at_centre = true;
  /// A valid match below this score also tries the template 4 px larger and smaller (the target
  /// came nearer or went away) and keeps the size that matches best. 0: the size never changes.
  double rescale_below = 0.9;
  /// Every this many pairs matched in both eyes, find the object the patch lies on (the finder's
  /// regions of one disparity, at half resolution in a window around the patch, then at full
  /// resolution around that region: see components/finder and object_centre) and move the tracked
  /// point toward the centre of its extent, a quarter of the way each pair and at most
  /// `recentre_rate_px`, never off the template. 0: never. A template seeded where the
  /// acquisition's search put the object (a quarter-resolution region, 0.5 deg off its centre as
  /// the median of generated scenes, up to 1.7 deg) otherwise keeps the gaze off its centre for
  /// good.
  int recentre_every_frames = 6;
  double recentre_rate_px = 1.0;
  /// Warp each eye's template for how the target looks where it is predicted: as an upright patch
  /// facing the eye, seen by an eye on a pan-tilt head (Gaze). Off-axis such a patch is stretched
  /// (sec²θ along the image radius, sec θ across it, θ off the optical axis) and, with the head
  /// tilted, turned; so a template taken off-axis (every acquisition by a search: the target is
  /// where the eyes do not yet look) no longer matched once the saccade had centred it: taken 15 to
  /// 20 deg off-axis in five generated scenes of seed 10, the centred target scored 0.54-0.68
  /// (invalid) in four. False: the template is used as taken (images that are not views: the
  /// tests' photographs moved by known amounts).
  bool perspective = true;
  /// Follow the target's distance with the template's size: with the eyes' vergence known (Gaze)
  /// and both eyes matched, the target's own vergence is the eyes' plus its disparity over the
  /// focal length, and the template grows or shrinks by the ratio of its tangents from one pair to
  /// the next (the distance's inverse). Trying 4 px larger or smaller only when the score falls
  /// (rescale_below) fell behind a target coming nearer fast: suite 016 of seed 10, 2.0 m to 0.9 m
  /// in 1.5 s, was lost at 0.9 m with the head fixating it exactly. Past twice the patch as taken
  /// (or at the largest template) the patch is taken again where it matched.
  bool scale_with_depth = true;
};

/// Throws std::invalid_argument naming the first parameter out of range.
void validate(const Config& config);

/// Where each eye's optical axis points when a pair is taken, deg: azimuth (pan + that eye's angle,
/// positive right) and elevation (tilt, positive up). From it the tracker predicts where the head's
/// own motion (a saccade, pursuit) has moved the patch in the image.
struct Gaze {
  double left_azimuth_deg = 0.0;
  double right_azimuth_deg = 0.0;
  double elevation_deg = 0.0;
  /// The pan joint alone, deg (each eye turns on the tilted head: its azimuth less pan is the
  /// eye's own angle); NaN: unknown, taken as the eyes' mean azimuth. It orients each eye about
  /// its optical axis for Config::perspective.
  double pan_deg = std::numeric_limits<double>::quiet_NaN();
};

/// Where to take a new template: its centre in each eye, px from the image centre (x right, y
/// down), and its side (rounded down to a multiple of 4, within [16, 128]).
struct Seed {
  double left_x_px = 0.0, left_y_px = 0.0;
  double right_x_px = 0.0, right_y_px = 0.0;
  int size_px = 64;
  /// The seed is an estimate of where the object is (a search's region): re-centring
  /// (recentre_every_frames) refines it toward the object's centre. False: the seed is the very
  /// point to track (the fixation point of a head that starts fixating its target), kept as is.
  bool recentre = true;
};

/// A seed at a search's candidate: its centre in each eye (the right eye's is the left's moved by
/// its disparity, on its own row); size_px as a Seed's default.
Seed centred_on(const finder::Candidate& c) noexcept;
/// The seed PatchTracker::reacquire() is given for a candidate: centred on it, its search radius
/// a quarter of the candidate's larger extent, at most 64 px.
Seed reacquire_seed(const finder::Candidate& c) noexcept;

/// Where the fixated patch is in one pair.
struct Result {
  bool valid = false;  ///< at least one eye matched with score >= min_score
  double x_px = 0.0;  ///< the patch's reference point from the image centre, x right (mean of eyes)
  double y_px = 0.0;  ///< y down
  double score = 0.0;       ///< the better eye's normalised correlation, [-1, 1]
  int eyes = 0;             ///< eyes that matched (0, 1, 2)
  bool acquired = false;    ///< a new template was taken from this pair (the result is its centre)
  bool redetected = false;  ///< found by the whole-image search (it was not near its prediction)
  int rescaled = 0;         ///< eyes whose template changed size in this pair
  int missed = 0;           ///< pairs in a row without a valid match (0 when valid)
  /// x_left - x_right of the reference point, px, when both eyes matched (else NaN): the patch's
  /// disparity, positive when it is nearer than the eyes' fixation point.
  double disparity_px = std::numeric_limits<double>::quiet_NaN();
  double weaker_score = 0.0;  ///< the worse eye's score when both matched, else 0
};

/// The fixated patch of each eye, tracked by normalised cross-correlation (as cv::matchTemplate's
/// TM_CCOEFF_NORMED), coarse to fine: a quarter-resolution search over ±search_px around the last
/// match, then the half- and full-resolution peaks within ±2 px of the level above, and a
/// parabola through the last for sub-pixel precision. The search starts where the head's own motion
/// since the last match (Gaze) has moved the patch; when neither eye finds it there, the whole
/// image is searched (at the template's size and the sizes a depth step gives). The template is
/// taken at a Seed (acquire(): a target found by a search of the pair) or, with acquire_at_centre,
/// around the image centre (the fixation point) on the first pair and after `reacquire_frames`
/// pairs without a match. It is not renewed while it matches, so the estimate does not drift
/// (renewing it where it matched whenever the score fell below 0.75-0.85 drifted: issue 5's
/// depth-ramp scenario, RMS 0.77-1.01 deg against 0.74). The reference point is the image centre at
/// the time of the template: the result is where that point of the target is now. A target that
/// comes nearer grows in the image and matches worse: below `rescale_below` the template is also
/// tried 4 px larger and smaller (resampled from the patch as acquired, around the same reference
/// point) and the better size kept.
class PatchTracker {
 public:
  explicit PatchTracker(const Config& config);

  /// Tracks both eyes of a pair (CV_8UC3 BGR or CV_8UC1, same size; at least patch_px + 8 on each
  /// side). `gaze`, when given, is where the eyes looked for this pair: the search starts where the
  /// head's motion since the last match has moved the patch. Without a template it acquires one at
  /// the image centre (acquire_at_centre) or returns invalid. Another size than the template's
  /// resets. noexcept: a bad image gives an invalid result.
  Result track(const cv::Mat& left, const cv::Mat& right, const Gaze* gaze = nullptr) noexcept;

  /// Takes new templates from this pair at `seed` (a target found by a search of the pair). The
  /// result is valid and says where the seed is (mean of both eyes), or invalid if the seed does
  /// not fit in the images.
  Result acquire(const cv::Mat& left, const cv::Mat& right, const Seed& seed,
                 const Gaze* gaze = nullptr) noexcept;

  /// While the target is missed (the last pair did not match it; lost() or not yet): whether it
  /// is at `seed` (one candidate of a search of this pair: its centre in each eye; its size_px the
  /// search's radius about it, at least search_px). Each eye's template is tried at the size the
  /// candidate's disparity gives the target's distance (with `gaze`; else at its size), warped for
  /// the candidate's place, and must match in both eyes at redetect_min_score, on one row, at the
  /// candidate's disparity. A size past the largest template the base gives is matched in the pair
  /// at half or a quarter resolution, and the templates then taken again at full resolution where
  /// it matched. Then the result is valid and redetected, as track()'s, and the target is tracked
  /// from there; else it is invalid and the target still missed. Matched in the last pair: invalid.
  Result reacquire(const cv::Mat& left, const cv::Mat& right, const Seed& seed,
                   const Gaze* gaze = nullptr) noexcept;

  /// Whether the scene holds an object at a point of the left image (px from its centre) at a
  /// disparity (x_left - x_right, px): the adapter answers with a search of the pair (a candidate
  /// whose box holds the point, at that disparity). Given one, a whole-image find more than
  /// search_px from where the target last matched is taken only when it answers true: a
  /// look-alike in the background is no object. It must not throw.
  using Verifier = std::function<bool(cv::Point2d left_px, double disparity_px)>;
  void set_verifier(Verifier verifier) { verifier_ = std::move(verifier); }

  /// Forgets the templates: the next pair is acquired.
  void reset() noexcept;
  bool acquired() const noexcept { return eyes_[0].acquired; }
  /// No match for reacquire_frames pairs, the templates kept (Config::forget_frames).
  bool lost() const noexcept { return acquired() && missed_ >= config_.reacquire_frames; }
  int missed() const noexcept { return missed_; }

 private:
  struct Eye {
    bool acquired = false;
    cv::Mat base;                ///< the grey patch as acquired, patch_px square
    cv::Point2d base_reference;  ///< the image centre at acquisition, in base coordinates
    /// Where base's centre was in the image when taken, px from the image centre, and how the eye
    /// was turned then (world from eye): the view its pixels show (Config::perspective).
    cv::Point2d base_at;
    cv::Matx33d base_turn = cv::Matx33d::eye();
    cv::Matx33d turn = cv::Matx33d::eye();  ///< how the eye is turned for this pair (Gaze)
    /// The template's pixels from base's, about their centres, beside the size's scale: the
    /// view at the predicted position from the view at base_at (identity without perspective).
    cv::Matx22d warp = cv::Matx22d::eye();
    cv::Mat tpl[3];              ///< the template at its current size: full, half, quarter
    cv::Point2d reference;       ///< base_reference at the current size
    cv::Point roi_tl;            ///< where grey[0] starts in the image (the last search)
    cv::Point2d last_tl;         ///< top-left of the last match, image coordinates
    double azimuth_deg = 0.0;    ///< where the eye looked at the last match (Gaze)
    double elevation_deg = 0.0;
    bool has_gaze = false;
    cv::Mat grey[3], scores, sum, sqsum, candidate;  ///< per-pair buffers, reused
    cv::Mat whole_grey, whole_small;                 ///< the whole-image search's
    mutable cv::Mat warped;   ///< the base at the template's size, before its warp
    double size_exact = 0.0;  ///< the template's side as the target's distance says, px
  };
  struct Match {
    bool valid = false;
    cv::Point2d offset;  ///< reference point from the image centre
    cv::Point2d tl;      ///< top-left of the match, image coordinates
    double score = -1.0;
  };

  /// Takes eye's template of `size_px` centred at `centre` (image coordinates); false if it does
  /// not fit.
  bool take_template(Eye& eye, const cv::Mat& image, cv::Point2d centre, int size_px) noexcept;
  /// The top-left of a `side_px` square centred at `centre`, as take_template places it; whether
  /// it lies inside an image of `image`'s size.
  static cv::Point square_tl(cv::Point2d centre, int side_px) noexcept;
  static bool fits(cv::Size image, cv::Point2d centre, int side_px) noexcept;
  /// Where the head's motion from the last match to `azimuth_deg`, `elevation_deg` has moved the
  /// last match's top-left (image coordinates).
  cv::Point2d predicted_tl(const Eye& eye, const cv::Mat& image, double azimuth_deg,
                           double elevation_deg) const noexcept;
  /// The best positions of eye's template in the whole image, quarter resolution, as top-lefts
  /// in full-resolution image coordinates (none scoring near min_score counts).
  /// Up to kPeaks of them, best first, each at least half the template from the others; returns
  /// how many.
  static constexpr int kPeaks = 3;
  int search_whole(Eye& eye, const cv::Mat& image, cv::Point2d tl[kPeaks]) noexcept;
  /// The whole-image search of both eyes at the template's size and at the sizes a depth step
  /// gives; on success the templates take the size found and `found` the matches.
  /// `gaze`, when given, says the eyes' vergence: a find at another size must then be at the
  /// disparity that size's depth step gives. `depth_step`: the last pair's match in both eyes
  /// stepped in depth; then every size is tried and the best find taken.
  bool redetect(const cv::Mat& left, const cv::Mat& right, const Gaze* gaze, Match found[2],
                bool depth_step = false) noexcept;
  static void remember_gaze(Eye& eye, const Gaze* gaze, bool left) noexcept;
  /// The centre of a `size_px` square at top-left `tl`, from the image's centre.
  static cv::Point2d centre_offset(const cv::Mat& image, const cv::Point2d& tl,
                                   int size_px) noexcept;
  /// The vergence, rad, of a point at `disparity_px` seen with `gaze`.
  double vergence_of(const Gaze& gaze, double disparity_px) const noexcept;
  /// A match in both eyes at `disparity_px`, seen with `gaze`: the last disparity, and the eyes'
  /// vergence it was measured at (NaN without a gaze).
  void remember_disparity(double disparity_px, const Gaze* gaze) noexcept;
  /// The target's distance before over after a match at `disparity_px` seen with `gaze` (NaN when
  /// either vergence is unknown or too small to tell: kMinVergenceRad).
  double depth_ratio(const Gaze& gaze, double disparity_px) const noexcept;
  /// Both eyes' turn for this pair (identity without a gaze).
  void set_turns(const Gaze* gaze) noexcept;
  /// Both eyes' templates back at `size_px` with the warps `warp` (as they were before a search
  /// tried other sizes and views).
  void put_back(const cv::Matx22d warp[2], int size_px) noexcept;
  /// Builds eye's template pyramid from its base patch scaled to `size_px` square.
  void set_size(Eye& eye, int size_px) noexcept;
  /// eye's base patch resampled to `size_px` square.
  void resample_base(const Eye& eye, int size_px, cv::Mat& out) const noexcept;
  /// The reference point (base_reference) in the coordinates of the base resampled to `size_px`.
  cv::Point2d reference_at(const Eye& eye, int size_px) const noexcept;
  /// A displacement in the template's pixels as one in base's (the inverse of scale and warp).
  cv::Point2d to_base(const Eye& eye, const cv::Point2d& template_px) const noexcept;
  /// With Config::perspective: the warp for a template whose centre is predicted at `at` (px from
  /// the image centre); rebuilds the template when it changed by more than 1 %.
  void look_from(Eye& eye, const cv::Point2d& at) noexcept;
  /// Tries the template 4 px larger and smaller at match m (from locate); true if one matched
  /// better and is now the template.
  bool rescale(Eye& eye, const Match& m) noexcept;
  /// The base just copied from the image at `tl`: its view is this pair's (no warp), and the
  /// template is rebuilt at its size.
  void viewed_from(Eye& eye, cv::Point tl, cv::Size image) noexcept;
  /// Takes eye's base again where m matched, at the template's size, the reference point kept;
  /// false when the patch is not inside the region last searched.
  bool retake(Eye& eye, const Match& m) noexcept;
  /// Config::scale_with_depth: the template at size_exact times `ratio` (m: this pair's match);
  /// 1 when its size changed.
  int follow_depth(Eye& eye, const Match& m, double ratio) noexcept;
  /// The template searched within ±radius_px (search_px when negative) of `around` (a top-left,
  /// image coordinates).
  Match locate(Eye& eye, const cv::Mat& image, cv::Point2d around, int radius_px = -1) noexcept;
  /// locate(), and where the template may stick out of the image within ±radius_px of `around`
  /// and does not match there at redetect_min_score, also with it cut to the part that lies inside
  /// the image wherever in that window it is (at least half its side and kMinVisiblePx each way):
  /// a target cut by the image's edge (reacquire()). The better match; its tl is the whole
  /// template's.
  Match locate_visible(Eye& eye, const cv::Mat& image, cv::Point2d around, int radius_px) noexcept;
  void to_grey(const cv::Mat& src, cv::Mat& dst) noexcept;
  /// The centre of the object the patch lies on, as an offset of the left eye's reference point
  /// (px): the extent of the finder's region under the patch, in a window around it; false when
  /// none is there or it reaches the window's edge (the next window is larger). With `gaze`, the
  /// centre of its extent in space (finder::ViewGeometry), else in the image.
  bool object_centre(const cv::Mat& left, const cv::Mat& right, const Match& l, const Match& r,
                     const Gaze* gaze, cv::Point2d& correction);
  /// Moves both eyes' reference points by `delta` px (image coordinates).
  void shift_reference(const cv::Point2d& delta) noexcept;

  Config config_;
  Eye eyes_[2];
  cv::Size size_;
  int missed_ = 0;
  double last_disparity_px_ = 0.0;  // left x - right x of the last match in both eyes
  // The eyes' vergence, rad, in the pair last_disparity_px_ was measured in; NaN without a gaze.
  double disparity_vergence_rad_ = std::numeric_limits<double>::quiet_NaN();
  // The target's vergence (the eyes' plus its disparity), rad, at the last match in both eyes with
  // a gaze (Config::scale_with_depth); NaN when not known.
  double target_vergence_rad_ = std::numeric_limits<double>::quiet_NaN();
  bool has_disparity_ = false;
  // The last pair's match in both eyes was at a depth more than kMaxDepthRatioStep from the
  // target's (last_disparity_px_ and target_vergence_rad_ are still the target's): this pair
  // searches the whole image at the sizes that depth step gives.
  bool depth_step_ = false;
  int since_recentre_ = 0;
  bool recentre_ = false;  // this template's seed is refined (Seed::recentre)
  // The object's centre in the left template's base coordinates (averaged measures).
  static constexpr double kCentreAveraging = 0.25;
  // The tracked point moves this share of the way to that centre each pair (at most
  // recentre_rate_px), until it is this near, px.
  static constexpr double kRecentreApproach = 0.25;
  static constexpr double kRecentreSettledPx = 0.1;
  bool has_centre_ = false;
  int window_half_px_ = 0;  // the extent's window, px each side (0: from the template's size)
  cv::Point2d centre_base_{0.0, 0.0};
  Verifier verifier_;            // far whole-image finds, checked against the scene (may be empty)
  finder::Finder local_finder_;  // re-centring's, half resolution
  finder::Finder fine_finder_;   // re-centring's second pass, full resolution, in small boxes
  cv::Mat shrunk_[2];            // reacquire()'s pair at a reduced resolution
};

}  // namespace fovea::patch_tracker
