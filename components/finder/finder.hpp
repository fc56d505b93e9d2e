#pragma once
// Finds the target in a whole stereo pair (issue 10 §3, "Acquire"): a dense disparity map at low
// resolution, regions of one surface (neighbours within a disparity tolerance), and the policy
// "the nearest large textured object". No DDS. See README.md for the method and the policy.

#include <array>
#include <cstddef>
#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

namespace fovea::finder {

/// Parameters; validate() throws std::invalid_argument naming the first bad one.
struct Config {
  int downscale = 4;            ///< full-resolution px per low-resolution px, [1, 8]
  int min_disparity_px = -128;  ///< px at full resolution, [-512, 511]: farthest searched
  int max_disparity_px = 128;   ///< px at full resolution, (min, 512]: nearest searched
  int block_px = 7;             ///< block matching window side, low-resolution px, odd, [3, 31]
  /// Mean |x-gradient| a block needs to be matched, clamped Sobel units (0..31) per px, [0, 31].
  double min_texture = 3.0;
  int uniqueness_percent = 25;  ///< best block cost must beat every other by this %, [0, 100]
  /// A left pixel is kept when the right view's best match points back to within this, low-res px,
  /// [0, 8].
  int lr_tolerance_px = 1;
  double min_area_px = 1500.0;  ///< smallest region kept, full-resolution px^2, [1, 1e7]
  double disparity_tolerance_px =
      4.0;  ///< neighbours within this belong to one region, full-res px, [0.25, 64]
  double tie_disparity_px =
      4.0;  ///< regions this close in disparity are ranked by area, full-res px, [0.25, 64]
  /// A region whose bounding box covers at least this share of the image is background (the far
  /// plane behind everything) and no candidate, [0.01, 1], unless what is matched around it (at
  /// least min_area_px of it) lies min_relief_px farther: an object so near it fills the view.
  double max_extent_fraction = 0.5;
  /// How much nearer than the matched pixels around it a region must be (the median disparity
  /// difference), full-resolution px, [0, 256]: pieces of the background are not objects.
  double min_relief_px = 8.0;
  /// Smallest candidate across in space, m, where the search knows its depth (Eyes with a
  /// baseline): the square root of its area times its distance over the focal length, [0, 10].
  /// 0: none. The area limit alone lets a small card near the eyes pass, since block matching
  /// widens a region by up to half a block on each side.
  double min_size_m = 0.0;
  /// A region whose box reaches an edge of either eye's image (at its disparity) and is narrower
  /// than this across that edge is the sliver of something the edge cuts, full-resolution px,
  /// [0, 1024]; 0: none. Its blocks lie partly beyond the view and can match another depth than
  /// its own (seed 10's 030: a 20 x 72 px piece of a wall at 5.1 m, at the left edge, read at
  /// 2.2 m and ranked before the target), and its size and centre are unknown. The default is a
  /// block (block_px x downscale).
  double min_edge_width_px = 28.0;

  void validate() const;
};

/// One region of one disparity, in full-resolution left-image coordinates.
struct Candidate {
  double x_px = 0.0;          ///< centre, px from the image centre ((W-1)/2), x right
  double y_px = 0.0;          ///< centre, px from the image centre ((H-1)/2), y down
  double disparity_px = 0.0;  ///< x_left - x_right of its content (positive: nearer than fixation)
  double area_px = 0.0;       ///< matched pixels of the region, full-resolution px^2
  double width_px = 0.0;      ///< bounding box, full-resolution px
  double height_px = 0.0;     ///< bounding box, full-resolution px
  double confidence = 0.0;    ///< share of the bounding box the region covers, [0, 1]
  double right_y_px = 0.0;    ///< the centre's row in the right eye (y_px unless rectified)
};

/// What find() saw. `candidates[0, count)` are sorted by the policy; best == candidates[0].
struct Result {
  static constexpr std::size_t kCapacity = 16;
  bool found = false;
  Candidate best;
  std::array<Candidate, kCapacity> candidates{};
  std::size_t count = 0;
  std::size_t regions = 0;  ///< regions of any size in the map (before min_area_px)
  bool accepted = false;    ///< false: the images were rejected (empty, type, size mismatch)
};

/// True when `a` ranks before `b` under the policy: the larger disparity (nearer) first, regions
/// within `tie_disparity_px` of each other (on a grid of that step) by area.
bool ranks_before(const Candidate& a, const Candidate& b, double tie_disparity_px) noexcept;

/// What the search knows of the eyes: how far they are verged and their focal length. Verged
/// eyes see a frontal plane with a disparity that grows towards the image sides and, away from the
/// middle row and column, with vertical disparity (at 15 deg and f = 534 px, 37 px in the
/// corners): block matching along rows then fails there, and its false matches outrank the
/// target. With Eyes the pair is first rectified: each eye's view turned by half the vergence
/// back to parallel optical axes, where a point at infinity has disparity 0 anywhere.
struct Eyes {
  double vergence_deg = 0.0;  ///< left eye - right eye (positive: converged)
  double focal_px = 0.0;      ///< full-resolution px, > 0
  /// Between the eyes' optical centres, m: with it a region's size is known in metres
  /// (Config::min_size_m). 0: unknown.
  double baseline_m = 0.0;
};

/// Where a view is in its eye, so that the disparities of its regions are depths: a point at
/// distance Z along the eyes' axes has disparity d = infinity_disparity_px + f B / Z (f B unknown,
/// it cancels). With it, a candidate's centre is the image of its box's centre in space, on the
/// plane fitted to the region's disparities, not the centre of its box in the image: a near object
/// seen obliquely is larger on its nearer side (a card 0.65 m away facing a point 15 cm below the
/// eyes: its box's centre 12 px above its own, 1.3 deg).
struct ViewGeometry {
  double infinity_disparity_px = 0.0;  ///< a point at infinity's disparity, full-resolution px
  /// The view's centre from the eye's principal point, px (a crop's offset in its image).
  double centre_x_px = 0.0, centre_y_px = 0.0;
  /// The views are verged eyes' own, not rectified: their horizontal disparity also varies with x
  /// by the vergence itself (a frontal plane's grows as x², which a plane fit off the middle reads
  /// as a slant), so only the vertical centre is taken in space. Turning about the vertical axes
  /// leaves it independent of y: its change along y is the object's slant.
  bool verged = false;
};

class Finder {
 public:
  /// Throws std::invalid_argument for a bad config (the parameter is named).
  explicit Finder(const Config& config);

  /// Searches a pair of the same size and type, CV_8UC3 (BGR) or CV_8UC1. Allocation-free after the
  /// first pair of a given size.
  Result find(const cv::Mat& left, const cv::Mat& right) noexcept;
  /// The same on the pair rectified for `eyes` (see Eyes): regions and the policy's ranking are
  /// those of the parallel views, searched from just beyond infinity (-16 px) over the config's
  /// width (max - min); candidates are given back in the eyes' own images (x_px, y_px of the left,
  /// disparity_px = x_left - x_right, right_y_px). An invalid `eyes` (focal_px <= 0) searches as
  /// find(left, right).
  Result find(const cv::Mat& left, const cv::Mat& right, const Eyes& eyes) noexcept;
  /// find(left, right) on views whose depths `view` gives (the rectified search knows them: its
  /// views are the parallel eyes' own): candidates centred in space (ViewGeometry).
  Result find(const cv::Mat& left, const cv::Mat& right, const ViewGeometry& view) noexcept;

  const Config& config() const noexcept { return config_; }
  /// The last low-resolution disparity map (CV_16S, 1/16 px, kInvalid where none), for diagnostics.
  const cv::Mat& disparity_map() const noexcept { return disparity_; }

  static constexpr std::int16_t kInvalid = INT16_MIN;

 private:
  void prepare(const cv::Mat& image, cv::Mat& grey, cv::Mat& small,
               std::vector<std::uint8_t>& gradient, double turn_rad) noexcept;
  void rectify(const cv::Mat& small, double turn_rad) noexcept;
  Result find_in_range(const cv::Mat& left, const cv::Mat& right) noexcept;
  void match() noexcept;
  void segment(Result& result) noexcept;
  bool cut_by_edge(int x_lo, int x_hi, int y_lo, int y_hi, int d16) const noexcept;
  void centre_in_space(std::size_t begin, std::size_t end, int x_lo, int x_hi, int y_lo, int y_hi,
                       double& cx, double& cy) const noexcept;

  Config config_;
  int min_d_ = 0, num_d_ = 1;  // low-resolution disparity range [min_d_, min_d_ + num_d_)
  int config_min_d_ = 0;       // min_d_ of the config's range
  bool rectified_ = false;     // this search's pair is rectified (find with Eyes)
  bool depth_known_ = false;   // this search's view_ holds (rectified or find with ViewGeometry)
  ViewGeometry view_;
  double half_vergence_rad_ = 0.0, focal_px_ = 0.0, baseline_m_ = 0.0;
  cv::Mat warped_;             // CV_8UC1, w_ x h_: one eye's small view, rectified
  std::array<double, Result::kCapacity> rank_key_{};       // rectified disparities, by candidate
  std::array<std::size_t, Result::kCapacity> order_{};     // candidates in the policy's order
  int w_ = 0, h_ = 0;          // low-resolution size
  cv::Mat grey_l_, grey_r_, small_l_, small_r_;
  std::vector<std::uint8_t> grad_l_, grad_r_;  // clamped x-gradients, 0..62 (31 = flat)
  std::vector<std::uint16_t> cost_;            // block SAD, [d][y][x]
  std::vector<std::uint16_t> column_, texture_;
  std::vector<std::uint8_t> diff_;  // one disparity's |gl - gr|, or the texture's |gl|
  std::vector<std::uint16_t> best_cost_, second_cost_, right_best_cost_;
  std::vector<std::int16_t> best_d_, right_best_d_;
  cv::Mat disparity_;                 // CV_16S, w_ x h_
  std::vector<std::int32_t> label_;   // region of each low-res pixel, -1 none
  std::vector<std::int32_t> queue_;   // flood-fill order: one region's pixels are contiguous
  std::vector<std::int16_t> values_;  // scratch for a region's median
  int full_w_ = 0, full_h_ = 0;
};

}  // namespace fovea::finder
