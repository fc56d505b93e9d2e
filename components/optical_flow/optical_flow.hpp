// Normal optical flow on log-polar stereo maps and the target's image velocity
// (report section 4.2, eq. 4.7-4.15).
#pragma once

#include <array>
#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

#include "logpolar/logpolar.hpp"

namespace fovea::optical_flow {

/// The report's 7-tap Gaussian (Fig. 4.3), applied along rings (ξ) and sectors (η) of the map.
inline constexpr std::array<float, 7> kGaussianTaps{0.0702f, 0.1311f, 0.1907f, 0.2161f,
                                                    0.1907f, 0.1311f, 0.0702f};

/// Separable 7-tap smoothing of a CV_32FC1 log-polar map: along η with wrap-around (sector 0
/// neighbours sector S−1), along ξ with the edge rings replicated. `out` and `scratch` are
/// (re)allocated only if their size or type differ; `in` and `out` may not be the same Mat.
void smooth_log_polar(const cv::Mat& in, cv::Mat& out, cv::Mat& scratch) noexcept;

struct Config {
  /// Fig. 4.3's Gaussian on the averaged map.
  bool spatial_smoothing = true;
  /// eq. 4.15: average of this and the previous spatially smoothed map.
  bool time_smoothing = true;
  /// Cells with |∇I| below this give no normal flow and are left out of the estimate, grey/px.
  double min_gradient = 1.0;
  /// The mask is dilated by this many cells (3 x 3 steps, sectors wrapping) before the estimate.
  /// The ZDF keeps cells with strong horizontal gradients (vertical edges), which constrain
  /// vertical motion poorly and bias it low (measured on the sim head: −31 % undilated, −14 % at
  /// 1, −10 % at 2); the neighbours on the same object restore the vertical gradients.
  int mask_dilation_cells = 2;
  /// Fewest usable masked cells for a valid velocity estimate.
  int min_cells = 20;
  /// Huber re-weighting passes after the least-squares solution (0 = plain least squares).
  int robust_iterations = 2;
  /// Aperture test: the smaller eigenvalue of the 2 x 2 normal matrix must be at least this
  /// fraction of the larger (gradients in one direction only give no 2-D velocity).
  double min_eigen_ratio = 0.02;
};

/// The target's image velocity over a mask, px/s, image axes (x right, y down).
struct Velocity {
  bool valid = false;
  double x_px_s = 0.0;
  double y_px_s = 0.0;
  int cells = 0;              ///< cells used
  double rms_residual = 0.0;  ///< of Ix u + Iy v + It over those cells, grey/s
  double eigen_ratio = 0.0;   ///< smaller / larger eigenvalue of the normal matrix
};

/// Per-frame normal flow of a verged stereo pair (eq. 4.14: both eyes averaged, as the eyes are
/// assumed verged on the target), and a least-squares velocity over the ZDF mask.
class NormalFlow {
 public:
  /// Keeps a reference to `retina` (it must outlive this) and allocates every buffer.
  /// Throws std::invalid_argument naming the parameter, its value and the valid range.
  NormalFlow(const logpolar::Retina& retina, const Config& config);

  /// Adds a frame: left and right grey maps (CV_32FC1, retina.map_size()), `dt_ns` since the
  /// previous frame. Returns true when the derivatives and normal flow are ready (from the second
  /// frame, the third with time smoothing). Bad maps or dt <= 0 return false and restart the
  /// history (the next frames rebuild it).
  bool update(const cv::Mat& left_map, const cv::Mat& right_map, std::int64_t dt_ns) noexcept;

  /// Least-squares velocity over the cells where `mask` (CV_8UC1, map size) is non-zero, solving
  /// [Ix Iy]·[u v]ᵀ = −It (eq. 4.8-4.9) with Huber re-weighting. Not valid before update() returned
  /// true, on a bad mask, with too few cells or when the gradients fail the aperture test.
  Velocity estimate(const cv::Mat& mask) noexcept;

  /// Forgets the frame history.
  void reset() noexcept { frames_ = 0; }
  bool ready() const noexcept { return ready_; }

  /// eq. 4.13 on the time-centred map, grey/px; eq. 4.15's temporal derivative, grey/s;
  /// eq. 4.12 normal flow u⊥, v⊥, px/s. All CV_32FC1 rings x sectors.
  const cv::Mat& gradient_x() const noexcept { return ix_; }
  const cv::Mat& gradient_y() const noexcept { return iy_; }
  const cv::Mat& temporal_derivative() const noexcept { return it_; }
  const cv::Mat& normal_flow_x() const noexcept { return u_; }
  const cv::Mat& normal_flow_y() const noexcept { return v_; }
  const Config& config() const noexcept { return config_; }

 private:
  const logpolar::Retina& retina_;
  Config config_;
  int frames_ = 0;
  bool ready_ = false;
  cv::Mat average_, scratch_, smooth_, smooth_prev_, time_smooth_, time_smooth_prev_, centred_;
  cv::Mat ix_, iy_, it_, u_, v_;
  cv::Mat dilated_, dilate_scratch_;  // estimate(): the dilated mask
  std::vector<float> residuals_;      // estimate(): one per usable cell
  std::vector<int> used_cells_;
};

}  // namespace fovea::optical_flow
