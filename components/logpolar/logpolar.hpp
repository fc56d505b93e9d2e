// Log-polar retina: Cartesian image -> space-variant log-polar map (report section 2.2).
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <mutex>
#include <opencv2/core.hpp>
#include <vector>

namespace fovea::logpolar {

namespace detail {
// The MONO8 window kernel's tables (logpolar/README.md). A bundle is up to 8 neighbouring cells
// whose runs, in every image row they cover, fit in one 64-byte window and in 8 lanes of at most
// 8 px. Per window row (one window of one image row: 16 bytes here and a 4-byte offset) one
// vpermb moves each run piece into its own 8-byte lane and one vpsadbw sums the lanes; the lanes
// accumulate in a register down the bundle's rows, and the bundle's cells are written once.
struct WindowRow {
  std::uint64_t mask;     // lane bytes in use (lane l is bytes 8 l ... 8 l + 7)
  std::uint8_t start[8];  // per lane: where its piece starts in the window
};
struct Bundle {
  std::int32_t cell[8];         // per slot: output float, cell x channels + channel; unused
                                // slots repeat slot 0 (written twice, same value)
  float inv_count[8];           // 1 / pixel count per slot's cell
  std::uint8_t lane_last[8];    // per slot: its last lane
  std::uint8_t lane_before[8];  // per slot: the lane before its first lane, 8 = none
  bool one_lane_each;           // every slot has one lane: lane_last[k] is slot k's lane
};
struct WindowGroup {
  std::int32_t rows;     // window rows per bundle
  std::int32_t bundles;  // consecutive bundles with that many
};
// The tables for one pixel format (1 or 3 bytes per pixel).
struct WindowTables {
  std::vector<WindowRow> rows;         // bundle by bundle
  std::vector<std::uint32_t> offsets;  // per window row: byte offset of its window in the image
  std::vector<Bundle> bundles;         // in order of window-row count
  std::vector<WindowGroup> groups;
};
}  // namespace detail

/// Retina geometry. A value of 0 asks for the derived default given below.
///
/// Rings are counted from the centre outwards: `fovea_rings()` linear rings cover rho < rho_min,
/// then `rings` logarithmic rings cover rho_min * k^i <= rho < rho_min * k^(i+1).
struct Geometry {
  /// Angular cells per ring (eta). Default 128 (anchors.md: works for +-100 px disparity).
  int sectors = 128;
  /// Logarithmic rings outside the fovea (xi). Default 52: rho_max = rho_min * k^52 = 246 px,
  /// half the height of a VGA image.
  int rings = 52;
  /// Fovea radius in px. 0 -> 1 / (2 tan(pi / sectors)) (20.4 px for 128 sectors): the radius at
  /// which a sector is 1 px wide, so the first logarithmic cells are about 1 px x 1 px.
  double rho_min_px = 0.0;
  /// Ratio of consecutive ring radii. 0 -> 1 + 2 pi / sectors (1.049 for 128): cells as long
  /// (radially) as they are wide (tangentially).
  double log_factor = 0.0;
};

/// A log-polar retina over a fixed W x H image with precomputed receptive-field tables.
///
/// Every Cartesian pixel belongs to exactly one cell; a cell's value is the mean of its pixels.
/// Pixels beyond rho_max belong to the outermost ring (it is open-ended), so the outermost ring is
/// flagged `open` and excluded from disparity matching. Cells without pixels (the innermost
/// foveal sectors, cells beyond the image border) take the pixel nearest to their centre.
///
/// Output maps are `rings_total() x sectors()` (row = ring xi, column = sector eta), float:
/// CV_32FC1 for MONO8 input, CV_32FC3 (B, G, R) for BGR8 input. Float because cell means are
/// fractional and sub-pixel disparity and the derivatives of eq. 4.13 need the fraction.
class Retina {
 public:
  /// Builds the lookup tables. `centre_x_px`, `centre_y_px` < 0 -> image centre ((W-1)/2,(H-1)/2).
  /// Throws std::invalid_argument naming the parameter, its value and the valid range.
  /// `use_simd` false forces the portable kernels (the tests run both against the oracle).
  Retina(int width_px, int height_px, const Geometry& geometry = {}, double centre_x_px = -1.0,
         double centre_y_px = -1.0, bool use_simd = true);

  int width_px() const noexcept { return width_px_; }
  int height_px() const noexcept { return height_px_; }
  int sectors() const noexcept { return sectors_; }
  int fovea_rings() const noexcept { return fovea_rings_; }
  int log_rings() const noexcept { return log_rings_; }
  int rings_total() const noexcept { return fovea_rings_ + log_rings_; }
  int cells() const noexcept { return rings_total() * sectors_; }
  double rho_min_px() const noexcept { return rho_min_px_; }
  double log_factor() const noexcept { return log_factor_; }
  double rho_max_px() const noexcept;
  double centre_x_px() const noexcept { return centre_x_px_; }
  double centre_y_px() const noexcept { return centre_y_px_; }
  /// cv::Size(sectors, rings_total) of the output map.
  cv::Size map_size() const noexcept { return {sectors_, rings_total()}; }

  /// Maps a CV_8UC1 or CV_8UC3 image of W x H to `out` (allocated only if its size or type differ,
  /// so a reused `out` makes this allocation-free, on any thread: the window kernels' lane sums
  /// are sized at construction). Thread-safe. Returns false, leaving `out`
  /// alone, if the image has another size or type.
  bool map(const cv::Mat& image, cv::Mat& out) const noexcept;

  /// Inverse map for display: each pixel takes its cell's value. `map` is CV_32FC1/C3 or
  /// CV_8UC1/C3 of map_size(); `out` gets W x H and the same type. Returns false on a bad map.
  bool inverse(const cv::Mat& map, cv::Mat& out) const noexcept;

  /// Ring (xi) and sector (eta) of the continuous point (x, y), pixel centres at integers.
  /// Returns the cell index ring * sectors + sector.
  int cell_at(double x_px, double y_px) const noexcept;
  /// Cell index of pixel (x, y).
  int cell_of_pixel(int x_px, int y_px) const noexcept {
    return cell_of_pixel_[static_cast<std::size_t>(y_px) * width_px_ + x_px];
  }
  /// Number of row runs (maximal horizontal spans of pixels of one cell): map() does one
  /// scatter per run, so this, not the pixel count, drives its cost.
  int row_runs() const noexcept { return static_cast<int>(runs_.size()); }
  /// MONO8 with AVX-512 VBMI: the runs regrouped into window rows (one 64-byte window of one
  /// image row, up to 8 pieces of the runs of up to 8 neighbouring cells), the count that drives
  /// map()'s cost there; 0 when that kernel is not in use (no AVX-512 VBMI, use_simd false, or an
  /// image narrower than 64 px).
  int window_rows() const noexcept { return static_cast<int>(mono_windows_.rows.size()); }
  /// Number of image pixels in `cell`.
  int pixel_count(int cell) const noexcept { return pixel_count_[cell]; }
  /// True for the cells of the open outermost ring (they also collect pixels beyond rho_max).
  bool is_open(int cell) const noexcept { return cell / sectors_ == rings_total() - 1; }
  /// Centre of a cell in image px: centroid of its pixels, or the nominal log-polar centre for a
  /// cell without pixels.
  cv::Point2d cell_centre_px(int cell) const noexcept { return cell_centre_px_[cell]; }
  /// Nominal radius of the centre of ring `ring` in px.
  double ring_centre_rho_px(int ring) const noexcept;
  /// d rho / d xi at ring `ring` in px per ring: rho * ln k for logarithmic rings, the ring width
  /// in the fovea.
  double drho_dxi_px(int ring) const noexcept;

 private:
  struct Run {
    std::int32_t end_x;  // exclusive
    std::int32_t cell;
  };

  int width_px_;
  int height_px_;
  int sectors_;
  int fovea_rings_;
  int log_rings_;
  double rho_min_px_;
  double log_factor_;
  double centre_x_px_;
  double centre_y_px_;
  double fovea_ring_width_px_;
  double inv_log_k_;
  bool has_ssse3_ = false;  // SIMD run sums for BGR8

  // Window kernels (AVX-512 VBMI, see detail::), built when the CPU has it.
  bool window_kernel_ = false;
  detail::WindowTables mono_windows_;
  detail::WindowTables bgr_windows_;
  // The window kernel's lane sums, sized for the larger table; shared by copies of this retina.
  struct LaneSums {
    struct Slot {
      std::mutex mutex;
      std::vector<std::uint64_t> sums;
    };
    std::array<Slot, 2> slots;
  };

  std::shared_ptr<LaneSums> lanes_;
  void build_window_kernel(int bytes_per_px, detail::WindowTables& tables) const;

  std::vector<std::int32_t> cell_of_pixel_;  // W*H
  std::vector<Run> runs_;                    // row-major runs of equal cell
  std::vector<std::int32_t> row_first_run_;  // H+1 offsets into runs_
  std::vector<std::int32_t> pixel_count_;    // per cell
  std::vector<float> inv_count_;             // per cell, 0 for empty cells
  std::vector<std::int32_t> empty_cells_;    // cells without pixels
  std::vector<cv::Point> empty_source_;      // nearest pixel (x, y) for each empty cell
  std::vector<cv::Point2d> cell_centre_px_;
};

/// Derivatives on the log-polar grid in index units (central differences; eta wraps around,
/// xi is one-sided at the first and last ring). `map` is CV_32FC1; outputs are CV_32FC1.
void derivative_xi(const cv::Mat& map, cv::Mat& d_xi);
void derivative_eta(const cv::Mat& map, cv::Mat& d_eta);

/// Cartesian gradient from the log-polar derivatives, eq. 4.1 / 4.13:
///   dI/dx = cos(theta) / (rho ln k) dI/dxi - alpha sin(theta) / rho dI/deta
///   dI/dy = sin(theta) / (rho ln k) dI/dxi + alpha cos(theta) / rho dI/deta
/// with theta = eta / alpha, alpha = sectors / (2 pi) and rho = rho_min k^xi; in the fovea
/// rho ln k is replaced by the linear ring width (drho_dxi_px). Image axes: x right, y down.
void gradient_xy(const Retina& retina, const cv::Mat& map, cv::Mat& d_x, cv::Mat& d_y);

}  // namespace fovea::logpolar
