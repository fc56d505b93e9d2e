#include "patch_tracker/patch_tracker.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <numbers>
#include <opencv2/core/hal/intrin.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <stdexcept>

namespace fovea::patch_tracker {
namespace {

// The image's centre, px from its top-left pixel's centre: the origin of every offset here.
cv::Point2d image_centre(const cv::Mat& image) {
  return {(image.cols - 1) / 2.0, (image.rows - 1) / 2.0};
}

// Pyramid levels: full, half and quarter resolution. The coarsest searches the whole region;
// each finer one this far around twice the peak of the one above.
constexpr int kLevels = 3;
constexpr int kRefineRadiusPx = 2;
// Another size must match this much better to replace the template's (a plain "better" let
// perspective and noise flip it back and forth on a target at a constant distance).
constexpr double kRescaleMargin = 0.01;
// The largest template side, also after resizing: window_dot sums side² products of up to 255²
// in 32 bits (128² · 255² = 1.07e9 < 2³¹).
constexpr int kMaxTemplatePx = 128;
// Two eyes' matches farther apart than this from their predictions, px, are not of one object.
constexpr double kEyesDisagreePx = 12.0;
// The coarse score is lower than the refined one (the template's detail is gone at a quarter):
// a coarse peak this much below min_score is still refined; and a confirmed find's weaker eye
// (Config::confirm_score) may score this much below it.
constexpr double kCoarseSlack = 0.15;
constexpr double kRadPerDeg = std::numbers::pi / 180.0;
// Below this target vergence (beyond 20 m with a 0.2 m baseline) the distance is not measured well
// enough to scale the template by (Config::scale_with_depth).
constexpr double kMinVergenceRad = 0.01;
// The most the target's distance may change from one pair to the next and be followed
// (Config::scale_with_depth): the suite's fastest depth ramps, 2.5 m/s at 1 m, change it by 8 %
// a pair at 30 Hz; its depth steps (0.3 m or more, within 0.5-3 m), by 10 % or more.
constexpr double kMaxDepthRatioStep = 0.1;
// A template at the largest size is taken again when the target has grown by this factor.
constexpr double kRetakeGrowth = 1.03;
// A template warped by more than this is taken again once the target is within kLandedPx of the
// image centre and matched at kRetakeScore (Config::perspective).
constexpr double kRetakeWarp = 0.03;
constexpr double kLandedPx = 24.0;
constexpr double kRetakeScore = 0.9;
// A template is warped again when its view's warp changed by more than this (Config::perspective):
// at 1 % the template was warped again every few pairs of sinusoid.xml's pursuit (the eyes' roll
// on the tilting head), each time resampled, and the gaze RMS rose from 0.154 to 0.166 deg.
constexpr double kWarpStep = 0.02;
// The smallest template, px, and the most the base patch is shrunk to make one: a target taken at
// 0.5 m and gone to 3 m (the suite's depth range) is a sixth of its size. (Shrinking loses none of
// what the smaller target shows; enlarging past 2x would invent detail, and stays limited.)
constexpr int kMinTemplatePx = 16;
constexpr int kMaxShrink = 6;
// The sizes a template can take from a base patch of side `base`, px.
constexpr int smallest_template(int base) { return std::max(kMinTemplatePx, base / kMaxShrink); }
constexpr int largest_template(int base) { return std::min(2 * base, kMaxTemplatePx); }

// The finder as re-centring uses it: around the patch's disparity only, and every region a
// candidate (relief and extent are what the acquisition ranks by; here the region is the one under
// the patch, whatever its surround). Re-centring runs it at `downscale` 2 (the acquisition's
// quarter resolution puts the centre 5 px off as the median of generated scenes, this 2 px) and 1:
// block matching fattens a region by up to half a block where its surround is textured, and so
// moves its centre, by up to 7 px at half resolution and 3 at full (PatchTracker::object_centre).
finder::Config local_finder_config(int downscale) {
  finder::Config c;
  c.downscale = downscale;
  c.min_disparity_px = -48;
  c.max_disparity_px = 48;
  c.min_relief_px = 0.0;
  c.max_extent_fraction = 1.0;
  c.min_edge_width_px = 0.0;  // a window's edge is not the view's
  return c;
}
// Re-centring takes the full-resolution region's centre when its box spans at least this share of
// the half-resolution region's, each way (the same object, not a piece of it).
constexpr double kSameRegionExtent = 0.8;
// Re-centring's full-resolution pass runs in boxes up to this area, px² (at most 3 ms here, every
// recentre_every_frames pairs): a box as large as a target 0.6 m away took 20 ms, and the region
// of so large an object breaks up at full resolution where its texture is weak.
constexpr int kFineBoxMaxAreaPx = 160 * 160;
// ... and from this side up: a box the window clipped narrower keeps the half-resolution centre.
// The fine finder searches disparities of ±48 px (local_finder_config), and in a box narrower than
// that range few pixels have every candidate inside it.
constexpr int kFineBoxMinSidePx = 48;
// A region is the patch's when its disparity is within this of the patch's, px.
constexpr double kRegionDisparityPx = 4.0;
// A lost target found again at a search's candidate (reacquire()) is matched at the candidate's
// disparity to within this, px: the candidate's is a region's, at a quarter resolution.
constexpr double kCandidateDisparityPx = 16.0;
// After a step in depth, how much better a whole-image find away from where the target stepped
// must match to be taken instead (PatchTracker::redetect).
constexpr double kStepElsewhereMargin = 0.05;
// The whole-image search's smallest template at another size than the template's, px.
constexpr int kMinShrunkSearchPx = 24;
// A lost target grown past the largest template its base gives is matched in the pair at half or
// a quarter resolution: the coarsest that leaves the template this side, px. Coarse, the template
// misses less of what the nearer target shows (detail the base never had, the view from nearer):
// seed 13's 002, stepped from 2.65 m to 0.56 m, scored 0.75 and 0.76 at half resolution (80 px),
// 0.81 and 0.84 at a quarter (40 px). Found, its templates are taken again at full resolution,
// at no less than kMinRetakenPx.
constexpr int kMaxReacquireShrink = 4;
constexpr int kMinShrunkPx = 32;
constexpr int kMinRetakenPx = 32;
// A candidate cut by the image's edge (a target that jumped toward it, one that large) is matched
// with the part of the template that lies inside the image, if at least half its side each way
// and this many px are left.
constexpr int kMinVisiblePx = 24;

template <typename T>
void require_in(const char* name, T value, T lo, T hi, const char* range) {
  if (!(value >= lo && value <= hi)) {
    std::ostringstream s;
    s << "patch_tracker: parameter '" << name << "' = " << value << " is out of range " << range;
    throw std::invalid_argument(s.str());
  }
}

// The vertex of the parabola through (-1, a), (0, b), (1, c), in [-0.5, 0.5] for a peak at b.
double parabola_peak(float a, float b, float c) noexcept {
  const double den = static_cast<double>(a) - 2.0 * b + c;
  if (!(den < 0.0)) return 0.0;
  return std::clamp(0.5 * (static_cast<double>(a) - c) / den, -0.5, 0.5);
}

// Σ T(i, j) R(x + i, y + j) over the template, with OpenCV's universal intrinsics (SSE2 here:
// pmaddwd, 16 bytes per two multiply-adds), exact in 32-bit integers, reduced once per position.
std::int32_t window_dot(const cv::Mat& tpl, const cv::Mat& region, int x, int y) noexcept {
  const int tw = tpl.cols;
  std::int32_t s = 0;
  int vec_end = 0;
#if CV_SIMD128
  vec_end = tw - tw % 16;
  cv::v_int32x4 acc = cv::v_setzero_s32();
  for (int j = 0; j < tpl.rows; ++j) {
    const std::uint8_t* t = tpl.ptr<std::uint8_t>(j);
    const std::uint8_t* r = region.ptr<std::uint8_t>(y + j) + x;
    for (int i = 0; i < vec_end; i += 16) {
      cv::v_uint16x8 t0, t1, r0, r1;
      cv::v_expand(cv::v_load(t + i), t0, t1);
      cv::v_expand(cv::v_load(r + i), r0, r1);
      acc += cv::v_dotprod(cv::v_reinterpret_as_s16(t0), cv::v_reinterpret_as_s16(r0));
      acc += cv::v_dotprod(cv::v_reinterpret_as_s16(t1), cv::v_reinterpret_as_s16(r1));
    }
  }
  s = cv::v_reduce_sum(acc);
#endif
  for (int j = 0; j < tpl.rows && vec_end < tw; ++j) {
    const std::uint8_t* t = tpl.ptr<std::uint8_t>(j);
    const std::uint8_t* r = region.ptr<std::uint8_t>(y + j) + x;
    for (int i = vec_end; i < tw; ++i) s += static_cast<std::int32_t>(t[i]) * r[i];
  }
  return s;
}

// Normalised cross-correlation of `tpl` at every position in `region` (both CV_8UC1), as
// cv::matchTemplate's TM_CCOEFF_NORMED: (Σ T I − Σ T Σ I / n) / sqrt(var T · var I). The
// products are summed as integers (window_dot) and the window sums of I come
// from integral images, so a search of a few hundred positions costs a few hundred dot products
// (matchTemplate goes through DFTs, whose fixed cost dominates at these sizes:
// patch_tracker_bench).
void ncc_map(const cv::Mat& region, const cv::Mat& tpl, cv::Mat& sum, cv::Mat& sqsum,
             cv::Mat& out) noexcept {
  const int tw = tpl.cols, th = tpl.rows;
  const int ow = region.cols - tw + 1, oh = region.rows - th + 1;
  out.create(oh, ow, CV_32FC1);
  cv::integral(region, sum, sqsum, CV_32S, CV_64F);
  const double n = static_cast<double>(tw) * th;
  double st = 0.0, stt = 0.0;
  for (int j = 0; j < th; ++j) {
    const std::uint8_t* t = tpl.ptr<std::uint8_t>(j);
    for (int i = 0; i < tw; ++i) {
      st += t[i];
      stt += static_cast<double>(t[i]) * t[i];
    }
  }
  const double var_t = stt - st * st / n;
  for (int y = 0; y < oh; ++y) {
    const std::int32_t* s0 = sum.ptr<std::int32_t>(y);
    const std::int32_t* s1 = sum.ptr<std::int32_t>(y + th);
    const double* q0 = sqsum.ptr<double>(y);
    const double* q1 = sqsum.ptr<double>(y + th);
    float* o = out.ptr<float>(y);
    for (int x = 0; x < ow; ++x) {
      const std::int32_t dot = window_dot(tpl, region, x, y);
      const double si = static_cast<double>(s1[x + tw] - s1[x] - s0[x + tw] + s0[x]);
      const double sii = q1[x + tw] - q1[x] - q0[x + tw] + q0[x];
      const double var_i = sii - si * si / n;
      const double den = std::sqrt(std::max(0.0, var_t * var_i));
      o[x] = den > 1e-6 * n ? static_cast<float>((dot - st * si / n) / den) : 0.0f;
    }
  }
}

}  // namespace

void validate(const Config& c) {
  require_in("patch_px", c.patch_px, 16, kMaxTemplatePx, "[16, 128]");
  if (c.patch_px % 4 != 0) {  // two halvings for the pyramid
    throw std::invalid_argument("patch_tracker: parameter 'patch_px' = " +
                                std::to_string(c.patch_px) + " must be a multiple of 4");
  }
  require_in("search_px", c.search_px, 4, 256, "[4, 256]");
  require_in("min_score", c.min_score, -1.0, 1.0, "[-1, 1]");
  require_in("reacquire_frames", c.reacquire_frames, 1, 1000, "[1, 1000]");
  require_in("forget_frames", c.forget_frames, 0, 1000, "[0, 1000]");
  require_in("rescale_below", c.rescale_below, 0.0, 1.0, "[0, 1]");
  require_in("max_row_disagreement_px", c.max_row_disagreement_px, 0.0, 1000.0, "[0, 1000]");
  require_in("focal_length_px", c.focal_length_px, 1.0, 1e5, "[1, 100000]");
  require_in("redetect_min_score", c.redetect_min_score, -1.0, 1.0, "[-1, 1]");
  require_in("max_disparity_change_px", c.max_disparity_change_px, 0.0, 10000.0, "[0, 10000]");
  require_in("same_depth_disparity_px", c.same_depth_disparity_px, 0.0, 10000.0, "[0, 10000]");
  require_in("confirm_score", c.confirm_score, 0.0, 1.0, "[0, 1]");
  require_in("recentre_every_frames", c.recentre_every_frames, 0, 1000, "[0, 1000]");
  require_in("recentre_rate_px", c.recentre_rate_px, 0.01, 100.0, "[0.01, 100]");
}

Seed centred_on(const finder::Candidate& c) noexcept {
  Seed seed;
  seed.left_x_px = c.x_px;
  seed.left_y_px = c.y_px;
  seed.right_x_px = c.x_px - c.disparity_px;
  seed.right_y_px = c.right_y_px;
  return seed;
}

Seed reacquire_seed(const finder::Candidate& c) noexcept {
  Seed seed = centred_on(c);
  seed.size_px = static_cast<int>(std::min(64.0, std::max(c.width_px, c.height_px) / 4.0));
  return seed;
}

PatchTracker::PatchTracker(const Config& config)
    : config_(config), local_finder_(local_finder_config(2)), fine_finder_(local_finder_config(1)) {
  validate(config_);
}

void PatchTracker::reset() noexcept {
  for (Eye& e : eyes_) e.acquired = false;
  missed_ = 0;
  has_disparity_ = false;
  disparity_vergence_rad_ = std::numeric_limits<double>::quiet_NaN();
  depth_step_ = false;
  since_recentre_ = 0;
  has_centre_ = false;
  window_half_px_ = 0;
  target_vergence_rad_ = std::numeric_limits<double>::quiet_NaN();
}

PatchTracker::Match PatchTracker::locate_visible(Eye& eye, const cv::Mat& image, cv::Point2d around,
                                                 int radius_px) noexcept {
  // The template's columns [x0, x1) and rows [y0, y1) that lie inside the image wherever within
  // ±radius_px of `around` it is, on multiples of 4 (its half and quarter levels cut alike).
  const int side = eye.tpl[0].cols;
  if (!(std::abs(around.x) < 1e6 && std::abs(around.y) < 1e6)) return {};
  const int ax = static_cast<int>(std::floor(around.x)),
            ay = static_cast<int>(std::floor(around.y));
  const int x0 = (std::max(0, radius_px - ax) + 3) / 4 * 4;
  const int y0 = (std::max(0, radius_px - ay) + 3) / 4 * 4;
  const int x1 = std::min(side, image.cols - ax - 1 - radius_px) / 4 * 4;
  const int y1 = std::min(side, image.rows - ay - 1 - radius_px) / 4 * 4;
  if (x0 == 0 && y0 == 0 && x1 == side && y1 == side) return locate(eye, image, around, radius_px);
  // Where it may still fit, the whole template first: it is more of the target.
  const Match whole_match = locate(eye, image, around, radius_px);
  if (whole_match.valid && whole_match.score >= config_.redetect_min_score) return whole_match;
  const int min_px = std::max(kMinVisiblePx, side / 2);
  if (x1 - x0 < min_px || y1 - y0 < min_px) return whole_match;
  cv::Mat whole[kLevels];
  for (int l = 0; l < kLevels; ++l) {
    whole[l] = eye.tpl[l];
    eye.tpl[l] = whole[l](cv::Rect(x0 >> l, y0 >> l, (x1 - x0) >> l, (y1 - y0) >> l));
  }
  const cv::Point2d reference = eye.reference;
  const cv::Point2d cut(x0, y0);
  eye.reference = reference - cut;
  Match m = locate(eye, image, around + cut, radius_px);
  for (int l = 0; l < kLevels; ++l) eye.tpl[l] = whole[l];
  eye.reference = reference;
  m.tl -= cut;  // the whole template's top-left (its reference point is m.offset's either way)
  const Match& better = m.score > whole_match.score ? m : whole_match;
  if (better.valid) eye.last_tl = better.tl;
  return better;
}

void PatchTracker::to_grey(const cv::Mat& src, cv::Mat& dst) noexcept {
  if (src.type() == CV_8UC3) {
    cv::cvtColor(src, dst, cv::COLOR_BGR2GRAY);
  } else {
    src.copyTo(dst);
  }
}

void PatchTracker::viewed_from(Eye& eye, cv::Point tl, cv::Size image) noexcept {
  const int p = eye.base.cols;
  eye.base_at = cv::Point2d(tl) + cv::Point2d((p - 1) / 2.0, (p - 1) / 2.0) -
                cv::Point2d((image.width - 1) / 2.0, (image.height - 1) / 2.0);
  eye.base_turn = eye.turn;
  eye.warp = cv::Matx22d::eye();
  set_size(eye, p);
}

cv::Point PatchTracker::square_tl(cv::Point2d centre, int side_px) noexcept {
  return {static_cast<int>(std::lround(centre.x - (side_px - 1) / 2.0)),
          static_cast<int>(std::lround(centre.y - (side_px - 1) / 2.0))};
}

bool PatchTracker::fits(cv::Size image, cv::Point2d centre, int side_px) noexcept {
  const cv::Point tl = square_tl(centre, side_px);
  return tl.x >= 0 && tl.y >= 0 && tl.x + side_px <= image.width && tl.y + side_px <= image.height;
}

bool PatchTracker::take_template(Eye& eye, const cv::Mat& image, cv::Point2d centre,
                                 int size_px) noexcept {
  const int p = size_px;
  if (!fits(image.size(), centre, p)) return false;
  const cv::Point tl = square_tl(centre, p);
  to_grey(image(cv::Rect(tl.x, tl.y, p, p)), eye.base);
  eye.base_reference = centre - cv::Point2d(tl);
  viewed_from(eye, tl, image.size());
  eye.size_exact = p;
  eye.last_tl = cv::Point2d(tl);
  eye.acquired = true;
  return true;
}

void PatchTracker::remember_gaze(Eye& eye, const Gaze* gaze, bool left) noexcept {
  eye.has_gaze = gaze != nullptr;
  if (gaze == nullptr) return;
  eye.azimuth_deg = left ? gaze->left_azimuth_deg : gaze->right_azimuth_deg;
  eye.elevation_deg = gaze->elevation_deg;
}

cv::Point2d PatchTracker::predicted_tl(const Eye& eye, const cv::Mat& image, double azimuth_deg,
                                       double elevation_deg) const noexcept {
  if (!eye.has_gaze) return eye.last_tl;
  // The patch's reference point seen at angle atan(x / f) off the optical axis; an eye that turned
  // by δ sees it at atan(x / f) − δ (right positive; image y down, elevation up).
  const double f = config_.focal_length_px;
  const cv::Point2d centre = image_centre(image);
  const cv::Point2d at = eye.last_tl + eye.reference - centre;
  const double turn_x = (azimuth_deg - eye.azimuth_deg) * kRadPerDeg;
  const double turn_y = (elevation_deg - eye.elevation_deg) * kRadPerDeg;
  const double ax = std::atan(at.x / f) - turn_x;
  const double ay = std::atan(at.y / f) + turn_y;
  constexpr double kMaxAngle = 1.4;  // rad: a point behind the eye is nowhere in the image
  if (std::abs(ax) > kMaxAngle || std::abs(ay) > kMaxAngle) return eye.last_tl;
  const cv::Point2d now(f * std::tan(ax), f * std::tan(ay));
  return eye.last_tl + (now - at);
}

namespace {

// How a small upright patch facing the eye looks at `at` (px from the image centre) to an eye
// turned by `turn` (world from eye; eye axes x right, y down, z forward, the world's those of the
// eye at zero joints, y down): the image displacement per unit move of the patch along its
// horizontal and its up axis, at unit distance. A template's pixels map by the ratio of two views.
cv::Matx22d view_at(const cv::Point2d& at, double focal_px, const cv::Matx33d& turn) noexcept {
  const cv::Vec3d d = cv::normalize(cv::Vec3d(at.x / focal_px, at.y / focal_px, 1.0));
  const cv::Vec3d up = turn.t() * cv::Vec3d(0.0, -1.0, 0.0);  // the world's up, in eye axes
  cv::Vec3d h = up.cross(d);
  const double n = cv::norm(h);
  if (n < 1e-6) return cv::Matx22d::eye() * focal_px;  // looking straight up or down
  h /= n;
  const cv::Vec3d v = d.cross(h);
  const double k = focal_px / (d[2] * d[2]);
  return cv::Matx22d(k * (h[0] * d[2] - d[0] * h[2]), k * (v[0] * d[2] - d[0] * v[2]),
                     k * (h[1] * d[2] - d[1] * h[2]), k * (v[1] * d[2] - d[1] * v[2]));
}

// The eye's turn on a pan-tilt head: pan (right positive) about the vertical, tilt (up positive)
// about the turned horizontal, then the eye's own angle (right positive) about its tilted vertical.
cv::Matx33d eye_turn(double pan_deg, double tilt_deg, double eye_deg) noexcept {
  auto yaw = [](double a) {
    return cv::Matx33d(std::cos(a), 0, std::sin(a), 0, 1, 0, -std::sin(a), 0, std::cos(a));
  };
  const double t = tilt_deg * kRadPerDeg;
  const cv::Matx33d pitch(1, 0, 0, 0, std::cos(t), -std::sin(t), 0, std::sin(t), std::cos(t));
  return yaw(pan_deg * kRadPerDeg) * pitch * yaw(eye_deg * kRadPerDeg);
}

bool is_identity(const cv::Matx22d& w) noexcept { return w == cv::Matx22d::eye(); }

// The largest difference between two warps' entries.
double largest_difference(const cv::Matx22d& a, const cv::Matx22d& b) noexcept {
  double d = 0.0;
  for (int i = 0; i < 4; ++i) d = std::max(d, std::abs(a.val[i] - b.val[i]));
  return d;
}

}  // namespace

void PatchTracker::resample_base(const Eye& eye, int size_px, cv::Mat& out) const noexcept {
  const int p = eye.base.cols;
  cv::Mat& sized = is_identity(eye.warp) ? out : eye.warped;
  if (size_px == p) {
    eye.base.copyTo(sized);
  } else {
    cv::resize(eye.base, sized, cv::Size(size_px, size_px), 0, 0,
               size_px < p ? cv::INTER_AREA : cv::INTER_LINEAR);
  }
  if (is_identity(eye.warp)) return;
  // The view's warp about the template's centre; what it pulls from beyond the patch's edge (a
  // shrink) repeats the edge.
  const double c = (size_px - 1) / 2.0;
  const cv::Matx22d& w = eye.warp;
  const cv::Point2d shift =
      cv::Point2d(c, c) - cv::Point2d(w(0, 0) * c + w(0, 1) * c, w(1, 0) * c + w(1, 1) * c);
  const cv::Matx23d a(w(0, 0), w(0, 1), shift.x, w(1, 0), w(1, 1), shift.y);
  cv::warpAffine(sized, out, a, cv::Size(size_px, size_px), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
}

cv::Point2d PatchTracker::to_base(const Eye& eye, const cv::Point2d& template_px) const noexcept {
  const double scale = static_cast<double>(eye.base.cols) / eye.tpl[0].cols;
  const cv::Matx21d v = eye.warp.inv() * cv::Matx21d(template_px.x, template_px.y);
  return cv::Point2d(v(0), v(1)) * scale;
}

void PatchTracker::set_turns(const Gaze* gaze) noexcept {
  for (int i = 0; i < 2; ++i) {
    if (gaze == nullptr) {
      eyes_[i].turn = cv::Matx33d::eye();
      continue;
    }
    const double azimuth = i == 0 ? gaze->left_azimuth_deg : gaze->right_azimuth_deg;
    const double pan = std::isfinite(gaze->pan_deg)
                           ? gaze->pan_deg
                           : 0.5 * (gaze->left_azimuth_deg + gaze->right_azimuth_deg);
    eyes_[i].turn = eye_turn(pan, gaze->elevation_deg, azimuth - pan);
  }
}

void PatchTracker::look_from(Eye& eye, const cv::Point2d& at) noexcept {
  if (!config_.perspective) return;
  const double f = config_.focal_length_px;
  const cv::Matx22d w = view_at(at, f, eye.turn) * view_at(eye.base_at, f, eye.base_turn).inv();
  if (largest_difference(w, eye.warp) <= kWarpStep) return;
  eye.warp = w;
  set_size(eye, eye.tpl[0].cols);
}

cv::Point2d PatchTracker::reference_at(const Eye& eye, int size_px) const noexcept {
  // Pixel centres scale about the patch's corner: u' + 1/2 = (u + 1/2) · size / p; the warp turns
  // the result about the template's centre.
  const double k = static_cast<double>(size_px) / eye.base.cols;
  const cv::Point2d sized =
      (eye.base_reference + cv::Point2d(0.5, 0.5)) * k - cv::Point2d(0.5, 0.5);
  if (is_identity(eye.warp)) return sized;
  const double c = (size_px - 1) / 2.0;
  const cv::Matx21d v = eye.warp * cv::Matx21d(sized.x - c, sized.y - c);
  return cv::Point2d(c + v(0), c + v(1));
}

void PatchTracker::set_size(Eye& eye, int size_px) noexcept {
  resample_base(eye, size_px, eye.tpl[0]);
  for (int l = 1; l < kLevels; ++l) {
    cv::resize(eye.tpl[l - 1], eye.tpl[l], cv::Size(size_px >> l, size_px >> l), 0, 0,
               cv::INTER_AREA);
  }
  eye.reference = reference_at(eye, size_px);
}

bool PatchTracker::rescale(Eye& eye, const Match& m) noexcept {
  const int now = eye.tpl[0].cols;
  const cv::Point2d target = m.tl + eye.reference;  // the reference point in the image
  const cv::Rect region(eye.roi_tl, eye.grey[0].size());
  // Grown to twice the patch as acquired, the template would only blur further: a target that
  // came nearer than half its distance at acquisition (generated scenario 032 of seed 10: 2 m to
  // 0.68 m) was lost there. The patch is taken again where it matched, at the size it has now
  // (the object seen at the resolution it now offers), its reference point kept.
  if (now + 4 > 2 * eye.base.cols && now + 4 <= kMaxTemplatePx) retake(eye, m);
  const int p = eye.base.cols;
  double best = m.score;
  int best_size = now;
  for (const int size : {now - 4, now + 4}) {
    if (size < std::max(kMinTemplatePx, p / kMaxShrink) || size > std::min(2 * p, kMaxTemplatePx)) {
      continue;
    }
    resample_base(eye, size, eye.candidate);
    const cv::Point2d tl = target - reference_at(eye, size);
    // ±kRefineRadiusPx around where the candidate's reference point meets the match's, within
    // the region searched (grey[0]).
    const cv::Rect window =
        cv::Rect(static_cast<int>(std::lround(tl.x)) - kRefineRadiusPx - region.x,
                 static_cast<int>(std::lround(tl.y)) - kRefineRadiusPx - region.y,
                 size + 2 * kRefineRadiusPx, size + 2 * kRefineRadiusPx) &
        cv::Rect(0, 0, region.width, region.height);
    if (window.width < size || window.height < size) continue;
    ncc_map(eye.grey[0](window), eye.candidate, eye.sum, eye.sqsum, eye.scores);
    double score = 0.0;
    cv::minMaxLoc(eye.scores, nullptr, &score);
    if (std::isfinite(score) && score > best + kRescaleMargin) {
      best = score;
      best_size = size;
    }
  }
  if (best_size == now) return false;
  set_size(eye, best_size);
  eye.size_exact = best_size;
  eye.last_tl = target - eye.reference;  // the next search starts where the match was
  return true;
}

bool PatchTracker::retake(Eye& eye, const Match& m) noexcept {
  const int now = eye.tpl[0].cols;
  const cv::Point2d target = m.tl + eye.reference;  // the reference point in the image
  const cv::Rect region(eye.roi_tl, eye.grey[0].size());
  const cv::Point tl(static_cast<int>(std::lround(m.tl.x)), static_cast<int>(std::lround(m.tl.y)));
  const cv::Rect patch(tl - region.tl(), cv::Size(now, now));
  if ((patch & cv::Rect(cv::Point(0, 0), region.size())) != patch) return false;
  eye.grey[0](patch).copyTo(eye.base);
  eye.base_reference = target - cv::Point2d(tl);
  viewed_from(eye, tl, size_);
  eye.last_tl = target - eye.reference;
  if (&eye == &eyes_[0]) has_centre_ = false;  // its average was in the old patch's pixels
  return true;
}

int PatchTracker::follow_depth(Eye& eye, const Match& m, double ratio) noexcept {
  eye.size_exact *= ratio;
  const int now = eye.tpl[0].cols;
  const int p = eye.base.cols;
  const int want = static_cast<int>(std::lround(eye.size_exact / 4.0)) * 4;
  // Past what the base can give (twice its side), or grown past the largest template by 3 % (a
  // 128 px template of fine texture 8 % smaller than the view fell from 0.95 to 0.69 in four
  // pairs): the patch again, as the target now looks.
  if ((want > 2 * p && now == std::min(2 * p, kMaxTemplatePx)) ||
      (now == kMaxTemplatePx && eye.size_exact > kRetakeGrowth * kMaxTemplatePx)) {
    if (retake(eye, m) && now == kMaxTemplatePx) eye.size_exact = now;
  }
  const int base = eye.base.cols;
  const int size = std::clamp(want, smallest_template(base), largest_template(base));
  // A whole step of 4 px past the template's size before it changes: the distance's noise (the
  // disparity's, a few tenths of a pixel) flipped a size near a rounding edge from pair to pair,
  // and the estimate with it (sinusoid.xml at 1 m: gaze RMS 0.154 -> 0.197 deg).
  if (size == eye.tpl[0].cols || std::abs(eye.size_exact - eye.tpl[0].cols) < 4.0) return 0;
  const cv::Point2d target = m.tl + eye.reference;
  set_size(eye, size);
  eye.last_tl = target - eye.reference;  // the next search starts where the match was
  return 1;
}

PatchTracker::Match PatchTracker::locate(Eye& eye, const cv::Mat& image, cv::Point2d around,
                                         int radius_px) noexcept {
  Match m;
  // The template's current size (square but while reacquire() tries a part of it).
  const int pw = eye.tpl[0].cols, ph = eye.tpl[0].rows;
  const int s = radius_px < 0 ? config_.search_px : radius_px;
  // The search region: the predicted top-left ± search_px, inside the image.
  if (!(std::abs(around.x) < 1e6 && std::abs(around.y) < 1e6)) return m;
  const int px = static_cast<int>(std::lround(around.x));
  const int py = static_cast<int>(std::lround(around.y));
  const int x0 = std::max(0, px - s), y0 = std::max(0, py - s);
  const int x1 = std::min(image.cols, px + s + pw), y1 = std::min(image.rows, py + s + ph);
  if (x1 - x0 < pw + 4 || y1 - y0 < ph + 4) return m;  // the patch has left the image
  const cv::Rect roi(x0, y0, x1 - x0, y1 - y0);
  to_grey(image(roi), eye.grey[0]);
  eye.roi_tl = roi.tl();
  for (int l = 1; l < kLevels; ++l) {
    const cv::Mat& finer = eye.grey[l - 1];
    cv::resize(finer, eye.grey[l], cv::Size(finer.cols / 2, finer.rows / 2), 0, 0, cv::INTER_AREA);
  }
  // Coarsest level: the whole region. Each finer level: ±kRefineRadiusPx around twice the peak
  // of the level above (a coarse peak is within half a coarse pixel, one finer pixel).
  cv::Point peak;       // top-left of the best match at the current level, region coordinates
  cv::Point window_tl;  // where the current level's scores start, region coordinates
  double best = 0.0;
  for (int l = kLevels - 1; l >= 0; --l) {
    const cv::Mat& grey = eye.grey[l];
    const cv::Mat& tpl = eye.tpl[l];
    cv::Rect window(0, 0, grey.cols, grey.rows);
    if (l < kLevels - 1) {
      window = cv::Rect(2 * peak.x - kRefineRadiusPx, 2 * peak.y - kRefineRadiusPx,
                        tpl.cols + 2 * kRefineRadiusPx, tpl.rows + 2 * kRefineRadiusPx) &
               window;
    }
    if (window.width < tpl.cols || window.height < tpl.rows) return m;
    ncc_map(grey(window), tpl, eye.sum, eye.sqsum, eye.scores);
    cv::minMaxLoc(eye.scores, nullptr, &best, nullptr, &peak);
    window_tl = window.tl();
    peak += window_tl;
  }
  if (!std::isfinite(best)) return m;
  // Sub-pixel: a parabola through the full-resolution peak and its neighbours along x and y.
  const cv::Mat& f = eye.scores;  // the full-resolution window's
  const cv::Point at = peak - window_tl;
  double dx = 0.0, dy = 0.0;
  if (at.x > 0 && at.x < f.cols - 1) {
    dx = parabola_peak(f.at<float>(at.y, at.x - 1), f.at<float>(at.y, at.x),
                       f.at<float>(at.y, at.x + 1));
  }
  if (at.y > 0 && at.y < f.rows - 1) {
    dy = parabola_peak(f.at<float>(at.y - 1, at.x), f.at<float>(at.y, at.x),
                       f.at<float>(at.y + 1, at.x));
  }
  const cv::Point2d tl(roi.x + peak.x + dx, roi.y + peak.y + dy);
  const cv::Point2d centre = image_centre(image);
  m.score = best;
  m.valid = best >= config_.min_score;
  m.offset = tl + eye.reference - centre;
  m.tl = tl;
  if (m.valid) eye.last_tl = tl;
  return m;
}

int PatchTracker::search_whole(Eye& eye, const cv::Mat& image, cv::Point2d tl[kPeaks]) noexcept {
  // The template's quarter level against the whole image at quarter resolution (a 160 x 120 map
  // for VGA), or its half level at half resolution for a template under 48 px (at a quarter, a
  // 40 px template is 10 px, and its peak comes and goes with the sampling phase): every
  // position, the same sums as the local search's coarsest level.
  const int level = eye.tpl[0].cols >= 48 ? kLevels - 1 : 1;
  const cv::Mat& tpl = eye.tpl[level];
  to_grey(image, eye.whole_grey);
  const int shrink = 1 << level;
  cv::resize(eye.whole_grey, eye.whole_small,
             cv::Size(eye.whole_grey.cols / shrink, eye.whole_grey.rows / shrink), 0, 0,
             cv::INTER_AREA);
  if (eye.whole_small.cols < tpl.cols || eye.whole_small.rows < tpl.rows) return 0;
  ncc_map(eye.whole_small, tpl, eye.sum, eye.sqsum, eye.scores);
  // Coarse peaks down to kCoarseSlack below min_score; the refined match decides. Several peaks,
  // not the best alone: at a quarter a noisy look-alike (what one eye sees where the target was)
  // can outscore the target itself, which refining tells apart.
  const int clear = std::max(1, tpl.cols / 2);
  int count = 0;
  for (; count < kPeaks; ++count) {
    double best = 0.0;
    cv::Point peak;
    cv::minMaxLoc(eye.scores, nullptr, &best, nullptr, &peak);
    if (!std::isfinite(best) || best < config_.min_score - kCoarseSlack) break;
    tl[count] = cv::Point2d(peak.x * shrink, peak.y * shrink);
    const cv::Rect around(peak.x - clear, peak.y - clear, 2 * clear + 1, 2 * clear + 1);
    eye.scores(around & cv::Rect(0, 0, eye.scores.cols, eye.scores.rows)).setTo(-1.0f);
  }
  return count;
}

cv::Point2d PatchTracker::centre_offset(const cv::Mat& image, const cv::Point2d& tl,
                                        int size_px) noexcept {
  return tl + cv::Point2d((size_px - 1) / 2.0, (size_px - 1) / 2.0) - image_centre(image);
}

void PatchTracker::put_back(const cv::Matx22d warp[2], int size_px) noexcept {
  for (int i = 0; i < 2; ++i) {
    if (eyes_[i].tpl[0].cols != size_px || eyes_[i].warp != warp[i]) {
      eyes_[i].warp = warp[i];
      set_size(eyes_[i], size_px);
    }
  }
}

bool PatchTracker::redetect(const cv::Mat& left, const cv::Mat& right, const Gaze* gaze,
                            Match found[2], bool depth_step) noexcept {
  // A size step of 1.4 (a target at 2 m stepping to 1.4 m) in either direction, then 2, 2.8 and
  // 4: the coarse search at a size more than about 20 % off does not find the target, and the
  // suite's depths (0.5-3 m) step by up to 6. Seed 10's 032 (0.68 m to 2.64 m) and seed 13's 019
  // (0.73 m to 2.84 m) step to a 3.9th, 39 % off 1/2.8: neither was found there, and 019's search
  // for a new target took a distractor then nearer than it. Shrunk, the template must keep 24 px:
  // a 16 px one matched some corner of another photograph at 0.79, and seed 10's 027 at half its
  // 40 px a patch of the background at 0.76, 35 px farther, which took the fixation (a target
  // that small and farther still is left to the search's candidates, reacquire()).
  constexpr double kScales[] = {1.0, 1.0 / 1.4, 1.4, 0.5, 2.0, 1.0 / 2.8, 2.8, 0.25, 4.0};
  const cv::Mat* images[2] = {&left, &right};
  const int now = eyes_[0].tpl[0].cols;
  const int base = eyes_[0].base.cols;
  cv::Point2d kept_tl[2] = {eyes_[0].last_tl, eyes_[1].last_tl};
  // The whole image is searched with the template as it looks where it was predicted; each peak
  // is refined with it as it looks there.
  const cv::Matx22d kept_warp[2] = {eyes_[0].warp, eyes_[1].warp};
  int best_size = 0;
  double best_score = -1.0;
  bool best_same_depth = false;
  Match best[2];
  // After a step in depth, the pair that stepped: where both eyes matched near their prediction.
  const Match local[2] = {found[0], found[1]};
  const bool have_local = depth_step && local[0].valid && local[1].valid;
  int near_size = 0;
  double near_score = -1.0;
  Match near[2];
  const double vergence_rad = gaze == nullptr ? 0.0 : vergence_of(*gaze, 0.0);
  for (const double k : kScales) {
    const int size = static_cast<int>(std::lround(now * k / 4.0)) * 4;
    if (k != 1.0 && (size == now || size < smallest_template(base) ||
                     size > largest_template(base) || (k < 1.0 && size < kMinShrunkSearchPx))) {
      continue;
    }
    put_back(kept_warp, size);
    // Each eye's peaks, refined.
    Match again[2][kPeaks];
    int peaks[2] = {0, 0};
    for (int i = 0; i < 2; ++i) {
      cv::Point2d tl[kPeaks];
      peaks[i] = search_whole(eyes_[i], *images[i], tl);
      for (int j = 0; j < peaks[i]; ++j) {
        // Each peak refined with the template as the target looks there (Config::perspective).
        look_from(eyes_[i], centre_offset(*images[i], tl[j], size));
        again[i][j] = locate(eyes_[i], *images[i], tl[j]);
      }
      eyes_[i].last_tl = kept_tl[i];
    }
    // One object: both eyes, well matched, on one row, at the disparity its size says (a depth
    // step from D to D/s makes the target s times larger and moves its disparity by about
    // f v (s - 1), v the eyes' vergence: 96 px for 0.6 m to 1.3 m at 19 deg); or matched less
    // well (min_score) but at its last depth and size, on the same row to a few pixels. Of the
    // pairs of peaks that are, the best matched.
    // The scale against the target's size now, which a template at its smallest or largest
    // size no longer is: the 16 px template of suite 029 (seed 10) at 2.8 m stood for a 12 px
    // target, and at 24 px found it, stepped to 1.45 m, at 39 px of disparity change, twice what
    // 24 / 16 predicted.
    const double exact = eyes_[0].size_exact > 0.0 ? eyes_[0].size_exact : now;
    const double scale = size == now ? 1.0 : size / exact;
    const double expected = config_.focal_length_px * vergence_rad * (scale - 1.0);
    // At another size the prediction is only as good as the size steps are fine: a true scale
    // within a fifth of the size tried moves the disparity by a fifth of f v s. The far
    // background, which a shrunk template can match, lies at about -f v: 30 % of the prediction,
    // 16 px at least, kept it out of steps to a half or less of the distance (in a run over two
    // hosts a background look-alike took the fixation after a 1 s outage), but not of a step to a
    // quarter, where 30 % of 0.75 f v reaches -0.98 f v: seed 18's 013, verged on 0.77 m, matched
    // the background at 7.6 m (-141 px; expected -110 +- 33) at a quarter size and fixated it to
    // the end; with a fifth of f v s the window is +- 16 px. Without the vergence, or at the same
    // size, max_disparity_change_px.
    const double tolerance =
        gaze != nullptr && size != now
            ? std::max(16.0, std::min(0.3 * std::abs(expected),
                                      0.2 * config_.focal_length_px * vergence_rad * scale))
            : config_.max_disparity_change_px;
    bool found_here = false;
    for (int a = 0; a < peaks[0]; ++a) {
      for (int b = 0; b < peaks[1]; ++b) {
        const Match& l = again[0][a];
        const Match& r = again[1][b];
        const double score = std::min(l.score, r.score);
        const double rows = std::abs(l.offset.y - r.offset.y);
        const double change = l.offset.x - r.offset.x - last_disparity_px_;
        const bool same_depth = has_disparity_ && size == now &&
                                std::abs(change) <= config_.same_depth_disparity_px &&
                                rows <= config_.max_row_disagreement_px / 4;
        const bool agree =
            l.valid && r.valid &&
            (same_depth ||
             (score >= config_.redetect_min_score && rows <= config_.max_row_disagreement_px &&
              (!has_disparity_ || std::abs(change - expected) <= tolerance)));
        // One eye sure of it, the other near it at the target's own depth and size: the target
        // seen turned by one eye (verged eyes looking off-axis).
        const bool confirmed = !agree && config_.confirm_score > 0.0 && has_disparity_ &&
                               size == now && std::max(l.score, r.score) >= config_.confirm_score &&
                               score >= config_.min_score - kCoarseSlack &&
                               rows <= config_.max_row_disagreement_px &&
                               std::abs(change) <= config_.same_depth_disparity_px;
        if ((agree || confirmed) && score > best_score) {
          best_score = score;
          best_size = size;
          best[0] = l;
          best[1] = r;
          found_here = true;
          best_same_depth = has_disparity_ && std::abs(change) <= config_.same_depth_disparity_px;
        }
        if ((agree || confirmed) && have_local && score > near_score &&
            std::hypot(l.offset.x - local[0].offset.x, l.offset.y - local[0].offset.y) <=
                config_.search_px &&
            std::hypot(r.offset.x - local[1].offset.x, r.offset.y - local[1].offset.y) <=
                config_.search_px) {
          near_score = score;
          near_size = size;
          near[0] = l;
          near[1] = r;
        }
      }
    }
    // Found at its own size and the target's depth: no other size is tried. Found at another
    // depth, or after a match that stepped in depth: the best of every size, since a target that
    // stepped is better matched at its new size and a look-alike at another depth is not. Suite
    // 029 of seed 10, 2.8 m to 1.45 m: at its 16 px a patch of the background 180 px below, 22 px
    // farther, matched at 0.85 and took the fixation; the target at 24 px matches at 0.95.
    if (found_here && k == 1.0 && !depth_step && best_same_depth) break;
  }
  // A step in depth leaves the target where it was in the image: a find elsewhere is taken over
  // one there only when it is clearly the better match. Scores at different sizes are not alike:
  // a smaller template matches more of any scene well. Seed 17's 022, a target stepping from 2.9
  // to 2.2 m, was matched where it was at 0.87 (at its old size) and 0.83 (1.4 times it); the
  // background 200 px away at 0.88 with the template at 0.54 of its size, which was fixated from
  // then on (a loss: 14.1 deg rms).
  if (near_size != 0 && best_score < near_score + kStepElsewhereMargin) {
    best_score = near_score;
    best_size = near_size;
    best[0] = near[0];
    best[1] = near[1];
  }
  // A find far from where the target last matched must be an object the scene holds there, not a
  // look-alike in the background (which the search of the pair never makes a candidate): seed
  // 19's 010 (a target stepping from 2.5 m to 0.76 m took a patch of the wall at 7.8 m, 0.79, for
  // it) and 027 (while an occluder crossed, a patch of the wall 12 px farther, 0.82).
  if (best_size != 0 && verifier_ &&
      std::hypot(best[0].tl.x - kept_tl[0].x, best[0].tl.y - kept_tl[0].y) > config_.search_px &&
      !verifier_(best[0].offset, best[0].offset.x - best[1].offset.x)) {
    best_size = 0;
  }
  if (best_size == 0) {
    put_back(kept_warp, now);
    return false;
  }
  const cv::Point2d centre = image_centre(left);
  for (int i = 0; i < 2; ++i) {
    if (eyes_[i].tpl[0].cols != best_size) set_size(eyes_[i], best_size);
    eyes_[i].size_exact = best_size;
    // The template warped for where it was found, and matched there again (the last peak
    // refined may have been another's).
    look_from(eyes_[i], centre_offset(*images[i], best[i].tl, best_size));
    if (best[i].valid) {
      const Match m = locate(eyes_[i], *images[i], best[i].tl);
      if (m.valid) best[i] = m;
    }
    eyes_[i].last_tl = best[i].tl;
    found[i] = best[i];
    // The weaker eye of a confirmed find: its template again, where it matched, the reference
    // point where it was found (so the estimate does not step).
    if (!best[i].valid && take_template(eyes_[i], *images[i], centre + best[i].offset, best_size)) {
      found[i].valid = true;
      if (i == 0) has_centre_ = false;  // the re-centring's average is in the old base's terms
    }
  }
  return true;
}

Result PatchTracker::acquire(const cv::Mat& left, const cv::Mat& right, const Seed& seed,
                             const Gaze* gaze) noexcept {
  Result r;
  const bool type_ok = (left.type() == CV_8UC3 || left.type() == CV_8UC1) &&
                       right.type() == left.type() && right.size() == left.size();
  if (!type_ok || left.cols < config_.patch_px + 8 || left.rows < config_.patch_px + 8) return r;
  reset();
  size_ = left.size();
  set_turns(gaze);
  const int size = std::clamp(seed.size_px - seed.size_px % 4, kMinTemplatePx, kMaxTemplatePx);
  const cv::Point2d centre = image_centre(left);
  const cv::Point2d at[2] = {centre + cv::Point2d(seed.left_x_px, seed.left_y_px),
                             centre + cv::Point2d(seed.right_x_px, seed.right_y_px)};
  const cv::Mat* images[2] = {&left, &right};
  for (int i = 0; i < 2; ++i) {
    if (!take_template(eyes_[i], *images[i], at[i], size)) {
      reset();
      return r;
    }
    remember_gaze(eyes_[i], gaze, i == 0);
  }
  recentre_ = seed.recentre;
  if (gaze != nullptr) {
    target_vergence_rad_ = (gaze->left_azimuth_deg - gaze->right_azimuth_deg) * kRadPerDeg +
                           (seed.left_x_px - seed.right_x_px) / config_.focal_length_px;
  }
  r.valid = true;
  r.acquired = true;
  r.score = 1.0;
  r.eyes = 2;
  r.x_px = (seed.left_x_px + seed.right_x_px) / 2.0;
  r.y_px = (seed.left_y_px + seed.right_y_px) / 2.0;
  r.disparity_px = seed.left_x_px - seed.right_x_px;
  r.weaker_score = 1.0;
  return r;
}

Result PatchTracker::reacquire(const cv::Mat& left, const cv::Mat& right, const Seed& seed,
                               const Gaze* gaze) noexcept {
  Result r;
  if (!acquired() || missed_ == 0 || left.size() != size_ || right.size() != size_ ||
      right.type() != left.type()) {
    return r;
  }
  set_turns(gaze);
  const int now = eyes_[0].tpl[0].cols;
  const cv::Matx22d kept_warp[2] = {eyes_[0].warp, eyes_[1].warp};
  const cv::Point2d kept_tl[2] = {eyes_[0].last_tl, eyes_[1].last_tl};
  // The size the target has at the candidate's distance: its template's side as its distance was
  // (size_exact) times the ratio of the distances, the inverse of the vergences'. Larger than the
  // largest template the base gives, the pair is matched at half or a quarter resolution.
  const double disparity = seed.left_x_px - seed.right_x_px;
  int size = now;
  int shrink = 1;
  double size_exact = eyes_[0].size_exact > 0.0 ? eyes_[0].size_exact : now;
  if (gaze != nullptr && std::isfinite(target_vergence_rad_) &&
      target_vergence_rad_ > kMinVergenceRad) {
    const double v = vergence_of(*gaze, disparity);
    if (!(v > kMinVergenceRad)) return r;  // beyond the distances told apart: not the target
    size_exact *= std::tan(v / 2.0) / std::tan(target_vergence_rad_ / 2.0);
    const int base = eyes_[0].base.cols;
    const int lo = smallest_template(base);
    const int hi = largest_template(base);
    if (size_exact > hi + 2.0) {
      while (shrink < kMaxReacquireShrink && size_exact / (2 * shrink) >= kMinShrunkPx) shrink *= 2;
    }
    // A size it cannot be matched at.
    if (size_exact < lo - 2.0 || size_exact / shrink > hi + 2.0) return r;
    size = std::clamp(static_cast<int>(std::lround(size_exact / shrink / 4.0)) * 4, lo, hi);
  }
  const cv::Mat* images[2] = {&left, &right};
  if (shrink > 1) {
    for (int i = 0; i < 2; ++i) {
      cv::resize(*images[i], shrunk_[i], cv::Size(left.cols / shrink, left.rows / shrink), 0, 0,
                 cv::INTER_AREA);
      images[i] = &shrunk_[i];
    }
  }
  // Offsets from the image centre scale with the resolution (the centres coincide when the
  // image's sides divide by `shrink`, as 640 x 480's do; else to within a pixel).
  const cv::Point2d centre = image_centre(*images[0]);
  const cv::Point2d at[2] = {cv::Point2d(seed.left_x_px, seed.left_y_px) / shrink,
                             cv::Point2d(seed.right_x_px, seed.right_y_px) / shrink};
  const int radius = std::max(config_.search_px, seed.size_px) / shrink;
  Match m[2];
  for (int i = 0; i < 2; ++i) {
    Eye& eye = eyes_[i];
    if (eye.tpl[0].cols != size) set_size(eye, size);
    // The view where the template's centre is, in full-resolution pixels.
    look_from(eye, (at[i] - (eye.reference - cv::Point2d((size - 1) / 2.0, (size - 1) / 2.0))) *
                       static_cast<double>(shrink));
    m[i] = locate_visible(eye, *images[i], centre + at[i] - eye.reference, radius);
    m[i].offset *= static_cast<double>(shrink);
  }
  const double found_disparity = m[0].offset.x - m[1].offset.x;
  // The eyes' rows differ as the candidate's do: verged eyes see an object off to the side and
  // below at another height in each (seed 18's 013: verged at 15.8 deg, the target 27 deg to the
  // side, its right-eye match 11 px lower, at 0.96 in both eyes; compared with the same row it
  // was turned down until a look-alike in the background was taken).
  const double candidate_rows = seed.right_y_px - seed.left_y_px;
  bool agree =
      m[0].valid && m[1].valid && std::min(m[0].score, m[1].score) >= config_.redetect_min_score &&
      std::abs(m[1].offset.y - m[0].offset.y - candidate_rows) <= config_.max_row_disagreement_px &&
      std::abs(found_disparity - disparity) <= kCandidateDisparityPx;
  // Found at a reduced resolution: each eye's template taken again at full resolution around the
  // point found, as large as the largest template, the target's size and the image allow (the
  // target seen at the resolution it now offers, as when a template outgrows its base).
  if (agree && shrink > 1) {
    const cv::Point2d full_centre = image_centre(left);
    int side = std::min(kMaxTemplatePx, static_cast<int>(size_exact) / 4 * 4);
    while (side >= kMinRetakenPx && !(fits(left.size(), full_centre + m[0].offset, side) &&
                                      fits(left.size(), full_centre + m[1].offset, side))) {
      side -= 4;
    }
    agree = side >= kMinRetakenPx;
    if (agree) {
      for (int i = 0; i < 2; ++i) {
        take_template(eyes_[i], i == 0 ? left : right, full_centre + m[i].offset, side);
      }
      has_centre_ = false;  // the re-centring's average is in the old base's terms
      // The reference point is the lost target's, refined while it was smaller: re-centring on
      // the region under a patch of so near and large an object is noise (seed 10's 020 at
      // 0.79 m, a 250 px target: measures 20-50 px apart from one to the next, which walked the
      // gaze 2-3 deg off it in 0.6 s).
      recentre_ = false;
    }
  }
  if (!agree) {
    put_back(kept_warp, now);  // still lost, as it was
    for (int i = 0; i < 2; ++i) eyes_[i].last_tl = kept_tl[i];
    return r;
  }
  for (int i = 0; i < 2; ++i) {
    if (shrink == 1) eyes_[i].size_exact = size_exact;
    remember_gaze(eyes_[i], gaze, i == 0);
  }
  missed_ = 0;
  depth_step_ = false;
  remember_disparity(found_disparity, gaze);
  if (gaze != nullptr) target_vergence_rad_ = vergence_of(*gaze, found_disparity);
  r.valid = true;
  r.redetected = true;
  r.eyes = 2;
  r.score = std::max(m[0].score, m[1].score);
  r.weaker_score = std::min(m[0].score, m[1].score);
  r.x_px = (m[0].offset.x + m[1].offset.x) / 2.0;
  r.y_px = (m[0].offset.y + m[1].offset.y) / 2.0;
  r.disparity_px = found_disparity;
  r.rescaled = size != now || shrink > 1 ? 2 : 0;
  return r;
}

bool PatchTracker::object_centre(const cv::Mat& left, const cv::Mat& right, const Match& l,
                                 const Match& r, const Gaze* gaze, cv::Point2d& correction) {
  // A window around the patch, twice the template each side or more (an object that reached the
  // last window's edge gets a window twice as large). The right eye's is the same window shifted
  // by the patch's disparity (whole pixels), so that the object lies near disparity 0 in it; both
  // are clipped alike, to whole finder pixels.
  const cv::Point2d centre = image_centre(left);
  const int half = std::clamp(std::max(eyes_[0].tpl[0].cols * 2, window_half_px_), 48, 320);
  const cv::Point2d at[2] = {centre + l.offset, centre + r.offset};
  const int ax = static_cast<int>(std::lround(at[0].x)),
            ay = static_cast<int>(std::lround(at[0].y));
  const int dx = static_cast<int>(std::lround(at[1].x)) - ax;
  const int dy = static_cast<int>(std::lround(at[1].y)) - ay;
  const int x0 = std::max({ax - half, 0, -dx}),
            x1 = std::min({ax + half, left.cols, left.cols - dx});
  const int y0 = std::max({ay - half, 0, -dy}),
            y1 = std::min({ay + half, left.rows, left.rows - dy});
  const int ds = local_finder_.config().downscale;
  const int w = (x1 - x0) / ds * ds, h = (y1 - y0) / ds * ds;
  if (w < 64 || h < 64) return false;
  const cv::Rect window(x0, y0, w, h);
  const double residual = (at[0].x - at[1].x) + dx;  // the patch's disparity in the windows
  // The region under the patch that `finder` finds in `win` (the left eye's; the right eye's is
  // shifted by (dx, dy)): at the patch's disparity, its box around the reference point; of
  // several (a region inside another's box), the one whose centre is nearest. Its centre as an
  // offset of the reference point, into `out`; `edge`: its box comes within `margin` px of the
  // window's edge, so the region may go on beyond it.
  const auto region_in = [&](finder::Finder& finder, const cv::Rect& win, double margin,
                             finder::Candidate& out, bool& edge) {
    // With the vergence known, the windows' disparities are depths (finder::ViewGeometry): the
    // region is centred in space, not in the image, where a near object seen obliquely is larger
    // on its nearer side; vertically only (the eyes' own views: ViewGeometry::verged). A point at
    // infinity has disparity -2 f tan(v / 2) in the eyes' images (near their centres), and dx
    // more in the windows.
    const cv::Point2d win_centre(win.x + (win.width - 1) / 2.0, win.y + (win.height - 1) / 2.0);
    finder::Result found;
    if (gaze != nullptr) {
      const double v = (gaze->left_azimuth_deg - gaze->right_azimuth_deg) * kRadPerDeg;
      const cv::Point2d offset = win_centre - centre;  // from the principal point
      const finder::ViewGeometry view{dx - 2.0 * config_.focal_length_px * std::tan(v / 2.0),
                                      offset.x, offset.y, true};
      found = finder.find(left(win), right(win + cv::Point(dx, dy)), view);
    } else {
      found = finder.find(left(win), right(win + cv::Point(dx, dy)));
    }
    // The reference point in the window's coordinates (from its centre, as the finder's).
    const cv::Point2d ref = at[0] - win_centre;
    const finder::Candidate* best = nullptr;
    double nearest = 1e18;
    for (std::size_t k = 0; k < found.count; ++k) {
      const finder::Candidate& c = found.candidates[k];
      if (std::abs(c.disparity_px - residual) > kRegionDisparityPx) continue;
      if (std::abs(ref.x - c.x_px) > c.width_px / 2 || std::abs(ref.y - c.y_px) > c.height_px / 2)
        continue;
      const double e = std::hypot(c.x_px - ref.x, c.y_px - ref.y);
      if (e < nearest) {
        nearest = e;
        best = &c;
      }
    }
    if (best == nullptr) return false;
    const double half_w = (win.width - 1) / 2.0, half_h = (win.height - 1) / 2.0;
    edge = best->x_px - best->width_px / 2 <= -half_w + margin ||
           best->x_px + best->width_px / 2 >= half_w - margin ||
           best->y_px - best->height_px / 2 <= -half_h + margin ||
           best->y_px + best->height_px / 2 >= half_h - margin;
    out = *best;
    out.x_px -= ref.x;
    out.y_px -= ref.y;
    return true;
  };
  finder::Candidate coarse;
  bool edge = false;
  if (!region_in(local_finder_, window, ds, coarse, edge)) return false;
  if (edge) {
    window_half_px_ = std::min(2 * half, 320);
    return false;
  }
  correction = cv::Point2d(coarse.x_px, coarse.y_px);
  // The same region at full resolution, in the half-resolution region's box grown by two of its
  // blocks each way, when it is the same object there: its edges are where block matching
  // fattened the half-resolution region less. Where the object's texture is weak its
  // full-resolution region breaks up, and the piece under the patch is not the object (a target
  // 0.6 m away stayed 3.5 deg off its centre): then the half-resolution centre stands. Fattening
  // moves a centre by half a block at most, and the two regions' by less than a half-resolution
  // block together: a piece further off is another segmentation (seed 10's 032 then walked to a
  // distractor, 19 deg RMS).
  const double block = static_cast<double>(local_finder_.config().block_px * ds);
  const cv::Point2d box_centre = at[0] + correction;
  const cv::Rect box =
      cv::Rect(static_cast<int>(std::floor(box_centre.x - coarse.width_px / 2 - 2 * block)),
               static_cast<int>(std::floor(box_centre.y - coarse.height_px / 2 - 2 * block)),
               static_cast<int>(std::ceil(coarse.width_px + 4 * block)),
               static_cast<int>(std::ceil(coarse.height_px + 4 * block))) &
      window;
  finder::Candidate piece;
  if (box.width >= kFineBoxMinSidePx && box.height >= kFineBoxMinSidePx &&
      box.area() <= kFineBoxMaxAreaPx && region_in(fine_finder_, box, 1.0, piece, edge) && !edge &&
      piece.width_px >= kSameRegionExtent * coarse.width_px &&
      piece.height_px >= kSameRegionExtent * coarse.height_px &&
      std::hypot(piece.x_px - coarse.x_px, piece.y_px - coarse.y_px) <= block) {
    correction = cv::Point2d(piece.x_px, piece.y_px);
  }
  return true;
}

void PatchTracker::shift_reference(const cv::Point2d& delta) noexcept {
  for (Eye& eye : eyes_) {
    eye.base_reference += to_base(eye, delta);
    eye.reference += delta;
  }
}

double PatchTracker::vergence_of(const Gaze& gaze, double disparity_px) const noexcept {
  return (gaze.left_azimuth_deg - gaze.right_azimuth_deg) * kRadPerDeg +
         disparity_px / config_.focal_length_px;
}

void PatchTracker::remember_disparity(double disparity_px, const Gaze* gaze) noexcept {
  last_disparity_px_ = disparity_px;
  disparity_vergence_rad_ =
      gaze != nullptr ? vergence_of(*gaze, 0.0) : std::numeric_limits<double>::quiet_NaN();
  has_disparity_ = true;
}

double PatchTracker::depth_ratio(const Gaze& gaze, double disparity_px) const noexcept {
  const double vergence = vergence_of(gaze, disparity_px);
  if (!std::isfinite(target_vergence_rad_) || vergence <= kMinVergenceRad ||
      target_vergence_rad_ <= kMinVergenceRad) {
    return std::numeric_limits<double>::quiet_NaN();
  }
  return std::tan(vergence / 2.0) / std::tan(target_vergence_rad_ / 2.0);
}

Result PatchTracker::track(const cv::Mat& left, const cv::Mat& right, const Gaze* gaze) noexcept {
  Result r;
  const bool type_ok = (left.type() == CV_8UC3 || left.type() == CV_8UC1) &&
                       right.type() == left.type() && right.size() == left.size();
  const int need = config_.patch_px + 8;
  if (!type_ok || left.cols < need || left.rows < need) return r;
  if (left.size() != size_) {
    reset();
    size_ = left.size();
  }
  const cv::Mat* images[2] = {&left, &right};
  set_turns(gaze);
  if (!eyes_[0].acquired || !eyes_[1].acquired) {
    if (!config_.acquire_at_centre) return r;
    const Seed centre{0.0, 0.0, 0.0, 0.0, config_.patch_px, false};
    return acquire(left, right, centre, gaze);
  }
  Match found[2];
  cv::Point2d around[2];
  for (int i = 0; i < 2; ++i) {
    Eye& eye = eyes_[i];
    around[i] = gaze == nullptr
                    ? eye.last_tl
                    : predicted_tl(eye, *images[i],
                                   i == 0 ? gaze->left_azimuth_deg : gaze->right_azimuth_deg,
                                   gaze->elevation_deg);
    // The template as the target looks where it is predicted (Config::perspective).
    look_from(eye, centre_offset(*images[i], around[i], eye.tpl[0].cols));
    found[i] = locate(eye, *images[i], around[i]);
  }
  // One eye sure of the target and the other not: the other eye searched again where the sure
  // one's match and the last disparity put the target, twice as far, with its template at the
  // sure one's size. One object at one distance has one size in both eyes, but rescale()
  // changes each eye's alone; and an eye that does not match has no prediction but its own last
  // match, which the target's motion leaves behind. Seed 11's 015, approaching from 1.2 to 0.6 m,
  // was hidden from the right eye by the occluder first, then from the left: the right eye found
  // it again and grew its template from 92 to 128 px with it, the left's stayed at 96 px and
  // searched where the target had been, so there was no disparity for a second, the vergence held
  // 11.7 deg short, and the target was lost.
  if (has_disparity_) {
    // The disparity the target has now: the last one, less the eyes' own vergence since (f dv,
    // vergence_of's terms). The last disparity alone is stale once the eyes verge on: seed 20's
    // 020, a card that stepped from 0.5 to 2.4 m, was matched in one eye from the pair where the
    // eyes, verging after it, had halved its disparity (-118 px to -64 px): the other eye was
    // searched 50 px from it, its disparity was never measured again, and the vergence, which
    // waits for it, held 6.7 deg off to the end (never acquired).
    const double expected_px =
        gaze != nullptr && std::isfinite(disparity_vergence_rad_)
            ? last_disparity_px_ +
                  config_.focal_length_px * (disparity_vergence_rad_ - vergence_of(*gaze, 0.0))
            : last_disparity_px_;
    for (int i = 0; i < 2; ++i) {
      const int o = 1 - i;
      if (!found[i].valid || found[o].valid || found[i].score < config_.redetect_min_score) {
        continue;
      }
      Eye& other = eyes_[o];
      if (config_.scale_with_depth && other.tpl[0].cols != eyes_[i].tpl[0].cols) {
        set_size(other, eyes_[i].tpl[0].cols);
        other.size_exact = eyes_[i].size_exact;
      }
      const cv::Point2d centre = image_centre(*images[o]);
      const double shift = i == 0 ? -expected_px : expected_px;  // x_l - x_r
      const cv::Point2d point = centre + found[i].offset + cv::Point2d(shift, 0.0);
      const Match again = locate(other, *images[o], point - other.reference, 2 * config_.search_px);
      if (again.valid) {
        found[o] = again;
        around[o] = point - other.reference;
      }
      break;
    }
  }
  // One object moves alike in both eyes from where each eye's prediction put it: when the eyes
  // disagree by more, one of them matched something else (an occluder crossing one eye's view
  // first, a look-alike), and the weaker match is dropped rather than averaged in. Alike but for
  // its disparity: a target moving in depth parts them along x by the change of its disparity,
  // which is followed up to kMaxDepthRatioStep of its vergence from one pair to the next (22 px
  // at 0.53 m). Suite 029 of seed 10, 0.53 m away and receding at 1.2 m/s, parted them by 16 px
  // in the first pair of its ramp, both eyes matching at 0.95 with the head fixating it exactly,
  // and one eye was dropped there and for the rest of the run.
  if (found[0].valid && found[1].valid) {
    const cv::Point2d moved = (found[0].tl - around[0]) - (found[1].tl - around[1]);
    const double depth_px =
        std::isfinite(target_vergence_rad_) && target_vergence_rad_ > 0.0
            ? kMaxDepthRatioStep * target_vergence_rad_ * config_.focal_length_px
            : 0.0;
    if (std::abs(moved.x) > kEyesDisagreePx + depth_px || std::abs(moved.y) > kEyesDisagreePx) {
      found[found[0].score < found[1].score ? 0 : 1].valid = false;
    }
  }
  // Neither eye near its prediction: the target jumped, was hidden and is back elsewhere, or
  // stepped in depth. The whole image, each eye, at the template's size and then at sizes a depth
  // step gives.
  // So also when one eye alone holds a weak match: after a jump one eye's search may settle on a
  // look-alike near the prediction (0.72, generated scenario 007 of seed 10, for 25 pairs while
  // the target was elsewhere). A confident single eye (the other occluded) is kept.
  const bool weak_single = found[0].valid != found[1].valid &&
                           std::max(found[0].score, found[1].score) < config_.redetect_min_score;
  if (((!found[0].valid && !found[1].valid) || weak_single) && config_.redetect) {
    r.redetected = redetect(left, right, gaze, found);
  } else if (depth_step_ && config_.redetect) {
    // The last pair matched at another depth: the target stepped in depth (and is larger or
    // smaller now), or both eyes matched something else at another depth. Suite 029 of seed
    // 10: its target stepped from 2.8 m to 1.45 m, and the 16 px template it had shrunk to
    // matched a patch of the background (5.9 m) at 0.96 in one eye and 0.83 in the other, near
    // where the target had been; the target itself, twice as large, matched worse. What the
    // whole image shows at the step's sizes is taken; else the local match, at its new depth.
    r.redetected = redetect(left, right, gaze, found, true);
    if (!r.redetected) {
      for (int i = 0; i < 2; ++i) found[i] = locate(eyes_[i], *images[i], around[i]);
    }
  }
  const bool after_step = depth_step_;
  depth_step_ = false;
  cv::Point2d sum(0.0, 0.0);
  for (int i = 0; i < 2; ++i) {
    Match& m = found[i];
    if (m.valid && m.score < config_.rescale_below && rescale(eyes_[i], m)) {
      m = locate(eyes_[i], *images[i], eyes_[i].last_tl);  // again, at the template's new size
      ++r.rescaled;
    }
    r.score = std::max(r.score, m.score);
    if (!m.valid) continue;
    remember_gaze(eyes_[i], gaze, i == 0);
    sum += m.offset;
    ++r.eyes;
  }
  if (found[0].valid && found[1].valid) {
    // Landed (Config::perspective): a template warped far from the view it was taken in is taken
    // again, as the target looks now that it is centred; the warp's approximations (an upright
    // patch facing the eye) and the edge it repeats where it shrinks are gone with it.
    if (config_.perspective && !r.redetected) {
      for (int i = 0; i < 2; ++i) {
        if (largest_difference(eyes_[i].warp, cv::Matx22d::eye()) > kRetakeWarp &&
            found[i].score >= kRetakeScore &&
            std::hypot(found[i].offset.x, found[i].offset.y) < kLandedPx) {
          retake(eyes_[i], found[i]);
        }
      }
    }
    const double disparity = found[0].offset.x - found[1].offset.x;
    // A match in both eyes at another depth than the target's (more than a pair's depth change
    // away): not taken as the target's depth until the next pair has searched for a step.
    if (config_.redetect && !r.redetected && !after_step && gaze != nullptr &&
        std::abs(depth_ratio(*gaze, disparity) - 1.0) > kMaxDepthRatioStep) {
      depth_step_ = true;
      r.eyes = 0;
      r.valid = false;
      r.missed = missed_;  // not a miss, nor a match to act on
      return r;
    }
    remember_disparity(disparity, gaze);
    r.disparity_px = last_disparity_px_;  // re-centring below moves both eyes' points alike
    r.weaker_score = std::min(found[0].score, found[1].score);
    if (recentre_ && config_.recentre_every_frames > 0 && !r.redetected &&
        ++since_recentre_ >= config_.recentre_every_frames) {
      since_recentre_ = 0;
      cv::Point2d correction;
      // The measure moves by a few pixels from one pair to the next (image noise, the parts of
      // the edges that correlate): it is averaged where it does not move, on the object, in the
      // coordinates of the template as acquired.
      bool measured = false;
      try {
        measured = object_centre(left, right, found[0], found[1], gaze, correction);
      } catch (const cv::Exception&) {  // OpenCV's allocations; this path is noexcept
      }
      if (measured) {
        const Eye& eye = eyes_[0];
        // Never off the template: what it was taken of is the object, and a measure that would
        // take the tracked point further (another object at the same depth beside it, a
        // background that correlates) would walk it off the target.
        const double side = eye.base.cols - 1.0;
        const cv::Point2d raw = eye.base_reference + to_base(eye, correction);
        const cv::Point2d measured(std::clamp(raw.x, 0.0, side), std::clamp(raw.y, 0.0, side));
        centre_base_ =
            has_centre_ ? centre_base_ + kCentreAveraging * (measured - centre_base_) : measured;
        has_centre_ = true;
      }
    }
    // Toward the object's centre a little each pair, a quarter of the way (at most
    // recentre_rate_px): a step of the estimate would read as a jump, and steps of a whole pixel
    // (0.1 deg), as it first went, as bursts of velocity the pursuit followed.
    if (has_centre_) {
      const Eye& eye = eyes_[0];
      const double scale = static_cast<double>(eye.tpl[0].cols) / eye.base.cols;
      const cv::Matx21d v = eye.warp * cv::Matx21d(centre_base_.x - eye.base_reference.x,
                                                   centre_base_.y - eye.base_reference.y);
      const cv::Point2d to_go = cv::Point2d(v(0), v(1)) * scale;
      const double norm = std::hypot(to_go.x, to_go.y);
      if (norm > kRecentreSettledPx) {
        const cv::Point2d step =
            to_go * (std::min(kRecentreApproach * norm, config_.recentre_rate_px) / norm);
        shift_reference(step);
        sum += 2.0 * step;  // both eyes' reference points moved
      }
    }
    // The template's size for the next pair, from the target's distance now.
    if (config_.scale_with_depth && gaze != nullptr) {
      // A step (a depth step, or a match on something else) is not followed: the whole-image
      // search sizes a step, and a size from a false match would lose the target for good
      // (suite 012 of seed 10, 1.4 m to 2.4 m in one pair). A find of that search is at the
      // size it was found at.
      const double ratio = depth_ratio(*gaze, last_disparity_px_);  // NaN: not known
      if (!r.redetected && std::abs(ratio - 1.0) <= kMaxDepthRatioStep) {
        for (int i = 0; i < 2; ++i) r.rescaled += follow_depth(eyes_[i], found[i], ratio);
      }
      target_vergence_rad_ = vergence_of(*gaze, last_disparity_px_);
    }
  }
  if (r.eyes == 0) {
    r.missed = ++missed_;
    if (missed_ >= config_.reacquire_frames + config_.forget_frames) reset();
    return r;
  }
  missed_ = 0;
  r.valid = true;
  r.x_px = sum.x / r.eyes;
  r.y_px = sum.y / r.eyes;
  return r;
}

}  // namespace fovea::patch_tracker
