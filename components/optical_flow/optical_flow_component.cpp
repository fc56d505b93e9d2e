// optical_flow: normal flow and the target's image velocity (optical_flow.hpp) on ports. Each
// LogPolarStereoImage (the trigger) advances the flow; the velocity is then estimated over the ZDF
// mask of the previous frame and published with this frame's stamp.
//
// The velocity is the mean over the frames the temporal derivative spans: with time smoothing
// I_t = (I(t) - I(t-2)) / 2 dt (eq. 4.15), so [t-2, t]; without, [t-1, t]. Its since_ns says so,
// so that the tracker subtracts the eyes' motion over the same interval, not at the last frame
// (measured: pairing it with the joints' velocity at the last frame made the pursuit loop unstable
// while the head accelerates).
//
// Why the previous frame's mask: with time smoothing (eq. 4.15) the derivatives are centred one
// frame back, so that mask marks the target where the derivatives see it; and the mask of this
// frame does not exist yet when its maps arrive (zdf works on the same sample in parallel). Masks
// are kept by stamp in a small ring and paired with the frame whose stamp they carry (else the
// newest one before it). On a simulated clock a frame's estimate waits until that mask is in (the
// mask input triggers too), or until a newer frame shows it will not come (counted): which thread
// delivered first must not change a lockstep run.
#include <array>
#include <memory>
#include <optional>
#include <string>
#include <type_traits>
#include <utility>

#include "common/logpolar_io.hpp"
#include "fovea/component.hpp"
#include "optical_flow/optical_flow.hpp"

namespace fovea::optical_flow {

class OpticalFlowComponent : public Component {
 public:
  static void declare(Declaration& d) {
    const Config c;
    d.doc(
        "Normal optical flow in log-polar (report section 4.2) and the target's image velocity "
        "over the ZDF mask");
    d.input<msg::LogPolarStereoImage>("logpolar",
                                      "verged log-polar stereo pair; one velocity per sample");
    d.input<msg::LogPolarMask>("mask", "zero-disparity mask of the same retina (paired by stamp)");
    d.output<msg::ImageVelocity>("velocity", "target image velocity, px/s, stamped like the image");
    d.param<bool>("spatial_smoothing")
        .default_value(c.spatial_smoothing)
        .doc("Fig. 4.3's 7-tap Gaussian on the averaged map");
    d.param<bool>("time_smoothing")
        .default_value(c.time_smoothing)
        .doc("eq. 4.15: average of this and the previous smoothed map");
    d.param<double>("min_gradient")
        .default_value(c.min_gradient)
        .unit("grey/px")
        .range(0, 10000)
        .doc("cells with a smaller |grad I| give no flow and are left out");
    d.param<int>("mask_dilation_cells")
        .default_value(c.mask_dilation_cells)
        .unit("cells")
        .range(0, 64)
        .doc("the mask is dilated by this much before the estimate (vertical edges alone bias it)");
    d.param<int>("min_cells")
        .default_value(c.min_cells)
        .unit("cells")
        .range(2, 1 << 24)
        .doc("fewest usable cells for a valid velocity");
    d.param<int>("robust_iterations")
        .default_value(c.robust_iterations)
        .range(0, 20)
        .doc("Huber re-weighting passes (0 = plain least squares)");
    d.param<double>("min_eigen_ratio")
        .default_value(c.min_eigen_ratio)
        .range(0, 1)
        .doc("aperture test: smaller / larger eigenvalue of the normal matrix must reach this");
  }

  void configure(Context& ctx) override {
    ctx_ = &ctx;
    image_in_ = ctx.input<msg::LogPolarStereoImage>("logpolar");
    mask_in_ = ctx.input<msg::LogPolarMask>("mask");
    out_ = ctx.output<msg::ImageVelocity>("velocity");
    config_.spatial_smoothing = ctx.param<bool>("spatial_smoothing");
    config_.time_smoothing = ctx.param<bool>("time_smoothing");
    config_.min_gradient = ctx.param<double>("min_gradient");
    config_.mask_dilation_cells = ctx.param<int>("mask_dilation_cells");
    config_.min_cells = ctx.param<int>("min_cells");
    config_.robust_iterations = ctx.param<int>("robust_iterations");
    config_.min_eigen_ratio = ctx.param<double>("min_eigen_ratio");
    const logpolar::Retina probe(64, 48);
    const NormalFlow check(probe, config_);  // a bad parameter stops the graph from starting
    const std::string prefix(ctx.name());
    valid_metric_ = ctx.metric(prefix + "_valid_frames");
    vx_metric_ = ctx.metric(prefix + "_x_px_s");
    vy_metric_ = ctx.metric(prefix + "_y_px_s");
    unpaired_metric_ = ctx.metric(prefix + "_unpaired_frames");
    stale_metric_ = ctx.metric(prefix + "_stale_masks");
    wait_for_masks_ = ctx.clock().simulated();
  }

  void step(const Trigger&) override {
    keep_masks();
    if (pending_ && mask_in(pending_->mask_stamp_ns)) finish();
    while (auto s = image_in_.take_latest()) {
      if (pending_) finish();  // a newer image: its mask will not come (counted)
      if (!ready_for(s->geometry()) || !maps_.read(*s)) continue;
      keep_masks();
      const std::int64_t stamp_ns = s->hdr().stamp_ns();
      const std::int64_t dt_ns = last_stamp_ns_ < 0 ? 0 : stamp_ns - last_stamp_ns_;
      const bool ready = flow_->update(maps_.left(), maps_.right(), dt_ns);
      if (!s.still_valid()) {
        flow_->reset();  // the maps were overwritten while read: the history is not to be trusted
        last_stamp_ns_ = before_last_stamp_ns_ = -1;
        continue;
      }
      Pending p;
      p.stamp_ns = stamp_ns;
      p.frame_id = s->hdr().frame_id();
      p.ready = ready;
      p.mask_stamp_ns = last_stamp_ns_ < 0 ? stamp_ns : last_stamp_ns_;
      p.since_ns = config_.time_smoothing && before_last_stamp_ns_ >= 0 ? before_last_stamp_ns_
                                                                        : p.mask_stamp_ns;
      before_last_stamp_ns_ = last_stamp_ns_;
      last_stamp_ns_ = stamp_ns;
      pending_ = p;
      // On a simulated clock the estimate waits for the previous frame's mask (zdf publishes it on
      // another thread; taking an older one would make the run depend on thread timing).
      if (!wait_for_masks_ || !p.ready || mask_in(p.mask_stamp_ns)) finish();
    }
  }

 private:
  // A frame whose flow is computed, waiting for its mask to estimate and publish the velocity.
  struct Pending {
    std::int64_t stamp_ns = 0, mask_stamp_ns = 0, since_ns = 0;
    std::remove_cvref_t<decltype(std::declval<msg::ImageVelocity>().hdr().frame_id())> frame_id{};
    bool ready = false;
  };

  bool mask_in(std::int64_t stamp_ns) const noexcept {
    if (!mask_in_.connected()) return true;
    for (const Mask& m : masks_) {
      if (m.stamp_ns >= stamp_ns) return true;
    }
    return false;
  }

  // Estimates over the mask of the pending frame's mask stamp (else the newest one before it) and
  // publishes the velocity.
  void finish() noexcept {
    const Pending p = *pending_;
    pending_.reset();
    Velocity v;
    const Mask* mask = mask_at(p.mask_stamp_ns);
    if (p.ready && mask != nullptr && mask->stamp_ns == p.mask_stamp_ns) {
      v = flow_->estimate(mask->cells);
    } else if (p.ready && mask != nullptr) {
      v = flow_->estimate(mask->cells);
      stale_metric_.set(static_cast<double>(++stale_));
    } else if (p.ready) {
      unpaired_metric_.set(static_cast<double>(++unpaired_));
    }
    msg::ImageVelocity out;
    out.hdr().stamp_ns(p.stamp_ns);
    out.hdr().frame_id(p.frame_id);
    out.since_ns(p.since_ns);
    out.valid(v.valid);
    out.velocity_x_px_s(static_cast<float>(v.x_px_s));
    out.velocity_y_px_s(static_cast<float>(v.y_px_s));
    out.cells(static_cast<std::uint32_t>(v.cells));
    out.rms_residual(static_cast<float>(v.rms_residual));
    out.eigen_ratio(static_cast<float>(v.eigen_ratio));
    out_.publish(out);
    if (v.valid) {
      valid_metric_.set(static_cast<double>(++valid_));
      vx_metric_.set(v.x_px_s);
      vy_metric_.set(v.y_px_s);
    }
  }

  struct Mask {
    std::int64_t stamp_ns = -1;
    cv::Mat cells;  // CV_8UC1, map size, allocated on a geometry change
  };

  // Copies the unread masks of this geometry into the ring (a few kB each).
  void keep_masks() noexcept {
    while (auto m = mask_in_.take()) {
      if (!components::same_geometry(m->geometry(), geometry_)) continue;
      Mask& slot = masks_[next_mask_++ % masks_.size()];
      const cv::Mat view(slot.cells.size(), CV_8UC1, const_cast<std::uint8_t*>(m->cells().data()));
      view.copyTo(slot.cells);
      slot.stamp_ns = m.still_valid() ? m->hdr().stamp_ns() : -1;
    }
  }

  const Mask* mask_at(std::int64_t stamp_ns) const noexcept {
    const Mask* best = nullptr;
    for (const Mask& m : masks_) {
      if (m.stamp_ns < 0 || m.stamp_ns > stamp_ns) continue;
      if (best == nullptr || m.stamp_ns > best->stamp_ns) best = &m;
    }
    return best;
  }

  // Rebuilds retina, flow and buffers for a new geometry (allocates; steady state does not).
  bool ready_for(const msg::RetinaGeometry& g) {
    if (flow_ && components::same_geometry(g, geometry_)) return true;
    if (bad_geometry_ && components::same_geometry(g, bad_)) return false;
    try {
      flow_.reset();
      retina_ = components::retina_for(g, msg::LogPolarMask().cells().size());
      flow_ = std::make_unique<NormalFlow>(*retina_, config_);
      maps_.allocate(*retina_);
      for (Mask& m : masks_) {
        m.stamp_ns = -1;
        m.cells.create(retina_->map_size(), CV_8UC1);
      }
      geometry_ = g;
      bad_geometry_ = false;
      last_stamp_ns_ = before_last_stamp_ns_ = -1;
      return true;
    } catch (const std::exception& e) {
      retina_.reset();
      bad_ = g;
      bad_geometry_ = true;
      ctx_->log(std::string("optical_flow: ") + e.what());
      return false;
    }
  }

  Context* ctx_ = nullptr;
  Input<msg::LogPolarStereoImage> image_in_;
  Input<msg::LogPolarMask> mask_in_;
  Output<msg::ImageVelocity> out_;
  Config config_;
  std::unique_ptr<logpolar::Retina> retina_;
  std::unique_ptr<NormalFlow> flow_;  // refers to *retina_
  components::GreyMaps maps_;
  std::array<Mask, 4> masks_;
  std::size_t next_mask_ = 0;
  msg::RetinaGeometry geometry_, bad_;
  bool bad_geometry_ = false;
  std::int64_t last_stamp_ns_ = -1, before_last_stamp_ns_ = -1;
  std::optional<Pending> pending_;
  bool wait_for_masks_ = false;
  std::uint64_t valid_ = 0, unpaired_ = 0, stale_ = 0;
  Metric valid_metric_, vx_metric_, vy_metric_, unpaired_metric_, stale_metric_;
};

}  // namespace fovea::optical_flow

FOVEA_COMPONENT(fovea::optical_flow::OpticalFlowComponent, "optical_flow")
