// centroid: the mask's centroid (centroid.hpp) on ports: LogPolarMask in, TargetEstimate out, one
// per mask, stamped like it. Angles from the focal length: azimuth = atan(x / f), elevation =
// -atan(y / f) (image y points down), relative to the eye's optical axis. The image velocity is
// not known here (optical_flow measures it): those fields are 0.
//
// With `guide` connected (another tracking scheme's TargetEstimate of the same images: the patch
// tracker, which finds the target by itself), each mask's centroid waits for the guide's estimate
// of its image (or a newer one: a guide that skipped the image) and guide.hpp chooses which of
// the two is published: the mask's while it holds the target, the guide's to acquire it, to follow
// a jump and to find it again.
#include <algorithm>
#include <array>
#include <memory>
#include <optional>
#include <string>

#include "centroid/centroid.hpp"
#include "centroid/guide.hpp"
#include "common/logpolar_io.hpp"
#include "common/stamped_ring.hpp"
#include "common/target_io.hpp"
#include "fovea/component.hpp"

namespace fovea::centroid {

class CentroidComponent : public Component {
 public:
  static void declare(Declaration& d) {
    const Config c;
    d.doc("Centroid of the zero-disparity mask (report section 4.2): where the fixated target is");
    d.input<msg::LogPolarMask>("mask", "zero-disparity mask");
    d.output<msg::TargetEstimate>(
        "target",
        "centroid (px from the image centre, x right, y down), azimuth and "
        "elevation (deg), area, confidence; velocity fields 0");
    d.param<std::string>("estimate")
        .default_value("area_weighted")
        .choices({"area_weighted", "extent"})
        .doc("area_weighted: the marks' centroid; extent: the centre of their trimmed bounding box");
    d.param<int>("cluster_dilation_cells")
        .default_value(c.cluster_dilation_cells)
        .unit("cells")
        .range(0, 64)
        .doc("marks this close form one cluster; only the largest counts (0 = all marks)");
    d.param<int>("extent_trim_cells")
        .default_value(c.extent_trim_cells)
        .unit("cells")
        .range(0, 1000)
        .doc("extent: outermost cells left out at each side");
    d.param<double>("min_area_px")
        .default_value(c.min_area_px)
        .unit("px")
        .range(0, 1e9)
        .doc("below this marked area the estimate is not valid");
    d.param<double>("half_confidence_area_px")
        .default_value(c.half_confidence_area_px)
        .unit("px")
        .range(0.001, 1e9)
        .doc("marked area at which the confidence is 1/2");
    d.param<double>("focal_length_px")
        .default_value(534)
        .unit("px")
        .range(1, 100000)
        .doc("focal length of the eye cameras: centroid to angles");
    d.input<msg::TargetEstimate>(
        "guide",
        "optional: another scheme's estimate of the same images (the patch tracker), which "
        "acquires the target and finds it again; the mask's centroid is published while it "
        "agrees with it");
    const GuideConfig g;
    d.param<double>("agree_px")
        .default_value(g.agree_px)
        .unit("px")
        .range(0.001, 1e4)
        .doc("guide: the mask's centroid holds the target while this close to the guide's");
    d.param<int>("coast_frames")
        .default_value(g.coast_frames)
        .unit("images")
        .range(0, 1000)
        .doc("guide: images the mask's centroid goes on alone while the guide is not valid");
  }

  void configure(Context& ctx) override {
    ctx_ = &ctx;
    in_ = ctx.input<msg::LogPolarMask>("mask");
    out_ = ctx.output<msg::TargetEstimate>("target");
    config_.estimate =
        ctx.param<std::string>("estimate") == "extent" ? Estimate::extent : Estimate::area_weighted;
    config_.cluster_dilation_cells = ctx.param<int>("cluster_dilation_cells");
    config_.extent_trim_cells = ctx.param<int>("extent_trim_cells");
    config_.min_area_px = ctx.param<double>("min_area_px");
    config_.half_confidence_area_px = ctx.param<double>("half_confidence_area_px");
    focal_length_px_ = ctx.param<double>("focal_length_px");
    guide_in_ = ctx.input<msg::TargetEstimate>("guide");
    guide_.emplace(GuideConfig{ctx.param<double>("agree_px"), ctx.param<int>("coast_frames")});
    const logpolar::Retina probe(64, 48);
    const Centroid check(probe, config_);  // a bad parameter stops the graph from starting
    const std::string prefix(ctx.name());
    valid_metric_ = ctx.metric(prefix + "_valid_frames");
    x_metric_ = ctx.metric(prefix + "_x_px");
    y_metric_ = ctx.metric(prefix + "_y_px");
    area_metric_ = ctx.metric(prefix + "_area_px");
    zdf_frames_metric_ = ctx.metric(prefix + "_zdf_frames");
    guided_frames_metric_ = ctx.metric(prefix + "_guided_frames");
  }

  void step(const Trigger&) override {
    while (auto g = guide_in_.take()) {
      guides_.add(g->hdr().stamp_ns(), TargetPx{g->valid(), g->centroid_x_px(), g->centroid_y_px(),
                                                g->area_px(), g->confidence()});
    }
    while (auto m = in_.take_latest()) {
      if (!ready_for(m->geometry())) continue;
      const cv::Mat mask(map_size_, CV_8UC1, const_cast<std::uint8_t*>(m->cells().data()));
      const Result r = centroid_->compute(mask);
      if (!m.still_valid()) continue;
      if (r.valid) {
        valid_metric_.set(static_cast<double>(++valid_));
        x_metric_.set(r.x_px);
        y_metric_.set(r.y_px);
      }
      area_metric_.set(r.area_px);
      const TargetPx zdf{r.valid, r.x_px, r.y_px, r.area_px, r.confidence};
      if (!guide_in_.connected()) {
        publish(m->hdr(), zdf);
        continue;
      }
      if (queued_ == pending_.size()) {  // full: the oldest cannot wait any longer
        answer(pending_[first_++ % pending_.size()]);
        --queued_;
      }
      pending_[(first_ + queued_++) % pending_.size()] = {m->hdr(), zdf};
    }
    // Answered in order once the guide's estimate of the image (or a newer one) is in.
    while (queued_ > 0 &&
           guides_.newest_ns() >= pending_[first_ % pending_.size()].hdr.stamp_ns()) {
      answer(pending_[first_++ % pending_.size()]);
      --queued_;
    }
  }

 private:
  struct Pending {
    msg::Header hdr;
    TargetPx zdf;
  };

  void answer(const Pending& p) noexcept {
    // The guide's estimate of the image, else of the newest one before it (the guide skipped this
    // one), else none.
    const TargetPx* g = guides_.at(p.hdr.stamp_ns());
    const TargetPx guide = g != nullptr ? *g : TargetPx{};
    const Source s = guide_->choose(p.zdf, guide);
    if (s == Source::zdf) zdf_frames_metric_.set(static_cast<double>(++zdf_frames_));
    if (s == Source::guide) guided_frames_metric_.set(static_cast<double>(++guided_frames_));
    publish(p.hdr, s == Source::zdf ? p.zdf : s == Source::guide ? guide : TargetPx{});
  }

  void publish(const msg::Header& hdr, const TargetPx& e) noexcept {
    msg::TargetEstimate t;
    components::fill_target(t, hdr, e.valid, e.x_px, e.y_px, e.valid ? e.area_px : 0.0,
                            e.valid ? e.confidence : 0.0, focal_length_px_);
    out_.publish(t);
  }

  // Rebuilds retina and centroid tables for a new geometry (allocates; steady state does not).
  bool ready_for(const msg::RetinaGeometry& g) {
    if (centroid_ && components::same_geometry(g, geometry_)) return true;
    if (bad_geometry_ && components::same_geometry(g, bad_)) return false;
    try {
      const auto retina = components::retina_for(g, msg::LogPolarMask().cells().size());
      centroid_ = std::make_unique<Centroid>(*retina, config_);  // keeps no reference to it
      map_size_ = retina->map_size();
      geometry_ = g;
      bad_geometry_ = false;
      return true;
    } catch (const std::exception& e) {
      centroid_.reset();
      bad_ = g;
      bad_geometry_ = true;
      ctx_->log(std::string("centroid: ") + e.what());
      return false;
    }
  }

  Context* ctx_ = nullptr;
  Input<msg::LogPolarMask> in_;
  Output<msg::TargetEstimate> out_;
  Input<msg::TargetEstimate> guide_in_;
  std::optional<Guide> guide_;
  components::StampedRing<TargetPx, 8> guides_;  // the guide's estimates, by their image's stamp
  std::array<Pending, 4> pending_{};
  std::size_t first_ = 0, queued_ = 0;
  std::uint64_t zdf_frames_ = 0, guided_frames_ = 0;
  Metric zdf_frames_metric_, guided_frames_metric_;
  Config config_;
  double focal_length_px_ = 534.0;
  std::unique_ptr<Centroid> centroid_;
  cv::Size map_size_;
  msg::RetinaGeometry geometry_, bad_;
  bool bad_geometry_ = false;
  std::uint64_t valid_ = 0;
  Metric valid_metric_, x_metric_, y_metric_, area_metric_;
};

}  // namespace fovea::centroid

FOVEA_COMPONENT(fovea::centroid::CentroidComponent, "centroid")
