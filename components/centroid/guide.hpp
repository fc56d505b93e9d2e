// Which estimate the report's scheme publishes for an image: the zero-disparity mask's own
// (centroid.hpp) while it holds the target, another tracking scheme's (the guide) to find it.
#pragma once

namespace fovea::centroid {

/// A target estimate in image px from the image centre (x right, y down), as both sources give.
struct TargetPx {
  bool valid = false;
  double x_px = 0.0;
  double y_px = 0.0;
  double area_px = 0.0;
  double confidence = 0.0;
};

struct GuideConfig {
  /// The mask's centroid holds the target while it is within this of the guide's estimate, px. On
  /// the suite's scenes, fixated exactly, the extent centroid moves 9 px RMS from one image to the
  /// next and is within 12 px of the target's centre in 75 % of them (centroid README: guide); a
  /// target the mask does not hold (another depth, another object winning the largest cluster)
  /// is further off. At 24 px the two sources differed by up to 2.6 deg when the published one
  /// changed, and the tracker took each change for a jump (suite 006 of seed 10: 19 saccades).
  double agree_px = 12.0;
  /// With the guide unsure (its estimate not valid: an occluder, a change of appearance), the
  /// mask's centroid alone goes on for at most this many images while it stays within agree_px
  /// of the last estimate published; then the target is lost until the guide finds it.
  int coast_frames = 5;
};

/// Where the published estimate came from.
enum class Source {
  zdf,    ///< the mask's centroid: the report's scheme is tracking
  guide,  ///< the guide's estimate: acquisition, a saccade, re-acquisition
  none,   ///< neither: not valid
};

const char* to_string(Source source) noexcept;

/// The report's pieces combined (issue 10 §3): a tracking scheme that finds the target by itself
/// (the patch tracker with its finder: acquisition, jumps, losses) guides the zero-disparity
/// filter's centroid, which follows the target once the eyes fixate it. Per image:
/// - guide valid, mask's centroid valid and within agree_px of it: the mask's;
/// - guide valid otherwise: the guide's (the mask marks another object, or nothing);
/// - guide not valid: the mask's while it holds (the last image's source was the mask, fewer than
///   coast_frames images in a row without a guide, within agree_px of the last published
///   estimate), else none.
class Guide {
 public:
  /// Throws std::invalid_argument naming the parameter, its value and the valid range.
  explicit Guide(const GuideConfig& config);

  /// Forgets the history (a new run).
  void reset() noexcept;

  /// The estimate to publish for one image, given both sources' estimates of that image.
  Source choose(const TargetPx& zdf, const TargetPx& guide) noexcept;

  const GuideConfig& config() const noexcept { return config_; }

 private:
  GuideConfig config_;
  Source last_ = Source::none;
  TargetPx last_published_;
  int coasted_ = 0;
};

}  // namespace fovea::centroid
