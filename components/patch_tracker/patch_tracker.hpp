// Foveal patch tracking: the appearance of what the eyes fixate, found again in each new pair.
#pragma once

#include <opencv2/core.hpp>

namespace fovea::patch_tracker {

struct Config {
  int patch_px = 64;         ///< side of the square template around the image centre (4k)
  int search_px = 32;        ///< search radius around the last match, px (full resolution)
  double min_score = 0.7;    ///< normalised correlation below which an eye's match is invalid
  int reacquire_frames = 5;  ///< after this many pairs without a valid match, take a new template
  /// A valid match below this score also tries the template 4 px larger and smaller (the target
  /// came nearer or went away) and keeps the size that matches best. 0: the size never changes.
  double rescale_below = 0.9;
};

/// Throws std::invalid_argument naming the first parameter out of range.
void validate(const Config& config);

/// Where the fixated patch is in one pair.
struct Result {
  bool valid = false;  ///< at least one eye matched with score >= min_score
  double x_px = 0.0;  ///< the patch's reference point from the image centre, x right (mean of eyes)
  double y_px = 0.0;  ///< y down
  double score = 0.0;     ///< the better eye's normalised correlation, [-1, 1]
  int eyes = 0;           ///< eyes that matched (0, 1, 2)
  bool acquired = false;  ///< a new template was taken from this pair (the result is (0, 0))
  int rescaled = 0;       ///< eyes whose template changed size in this pair
};

/// The fixated patch of each eye, tracked by normalised cross-correlation (as cv::matchTemplate's
/// TM_CCOEFF_NORMED), coarse to fine: a quarter-resolution search over ±search_px around the last
/// match, then the half- and full-resolution peaks within ±2 px of the level above, and a
/// parabola through the last for sub-pixel precision. The template is taken around the image centre
/// (the fixation point) when the first pair arrives, and again after `reacquire_frames` pairs
/// without a match (the eyes are still on the target if the tracker kept up: the centre is where it
/// was last seen). It is not renewed while it matches, so the estimate does not drift (renewing it
/// where it matched whenever the score fell below 0.75-0.85 drifted: issue 5's depth-ramp scenario,
/// RMS 0.77-1.01 deg against 0.74). The reference point is the image centre at the time of the
/// template: the result is where that point of the target is now. A target that comes nearer grows
/// in the image and matches worse: below `rescale_below` the template is also tried 4 px larger and
/// smaller (resampled from the patch as acquired, around the same reference point) and the better
/// size kept.
class PatchTracker {
 public:
  explicit PatchTracker(const Config& config);

  /// Tracks both eyes of a pair (CV_8UC3 BGR or CV_8UC1, same size; at least patch_px + 4 on each
  /// side). Another size than the template's resets and takes a new template. noexcept: a bad
  /// image gives an invalid result.
  Result track(const cv::Mat& left, const cv::Mat& right) noexcept;

  /// Forgets the templates: the next pair is acquired.
  void reset() noexcept;
  bool acquired() const noexcept { return eyes_[0].acquired; }

 private:
  struct Eye {
    bool acquired = false;
    cv::Mat base;                ///< the grey patch as acquired, patch_px square
    cv::Point2d base_reference;  ///< the image centre at acquisition, in base coordinates
    cv::Mat tpl[3];              ///< the template at its current size: full, half, quarter
    cv::Point2d reference;       ///< base_reference at the current size
    cv::Point roi_tl;            ///< where grey[0] starts in the image (the last search)
    cv::Point2d last_tl;         ///< top-left of the last match, image coordinates
    cv::Mat grey[3], scores, sum, sqsum, candidate;  ///< per-pair buffers, reused
  };
  struct Match {
    bool valid = false;
    cv::Point2d offset;  ///< reference point from the image centre
    cv::Point2d tl;      ///< top-left of the match, image coordinates
    double score = -1.0;
  };

  void acquire(Eye& eye, const cv::Mat& image) noexcept;
  /// Builds eye's template pyramid from its base patch scaled to `size_px` square.
  void set_size(Eye& eye, int size_px) noexcept;
  /// eye's base patch resampled to `size_px` square.
  void resample_base(const Eye& eye, int size_px, cv::Mat& out) const noexcept;
  /// The reference point (base_reference) in the coordinates of the base resampled to `size_px`.
  cv::Point2d reference_at(const Eye& eye, int size_px) const noexcept;
  /// Tries the template 4 px larger and smaller at match m (from locate); true if one matched
  /// better and is now the template.
  bool rescale(Eye& eye, const Match& m) noexcept;
  Match locate(Eye& eye, const cv::Mat& image) noexcept;
  void to_grey(const cv::Mat& src, cv::Mat& dst) noexcept;

  Config config_;
  Eye eyes_[2];
  cv::Size size_;
  int missed_ = 0;
};

}  // namespace fovea::patch_tracker
