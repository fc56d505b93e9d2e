// centroid: the mask's centroid (centroid.hpp) on ports: LogPolarMask in, TargetEstimate out, one
// per mask, stamped like it. Angles from the focal length: azimuth = atan(x / f), elevation =
// -atan(y / f) (image y points down), relative to the eye's optical axis. The image velocity is
// not known here (optical_flow measures it): those fields are 0.
#include <memory>
#include <string>

#include "centroid/centroid.hpp"
#include "common/logpolar_io.hpp"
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
    const logpolar::Retina probe(64, 48);
    const Centroid check(probe, config_);  // a bad parameter stops the graph from starting
    const std::string prefix(ctx.name());
    valid_metric_ = ctx.metric(prefix + "_valid_frames");
    x_metric_ = ctx.metric(prefix + "_x_px");
    y_metric_ = ctx.metric(prefix + "_y_px");
    area_metric_ = ctx.metric(prefix + "_area_px");
  }

  void step(const Trigger&) override {
    while (auto m = in_.take_latest()) {
      if (!ready_for(m->geometry())) continue;
      const cv::Mat mask(map_size_, CV_8UC1, const_cast<std::uint8_t*>(m->cells().data()));
      const Result r = centroid_->compute(mask);
      if (!m.still_valid()) continue;
      msg::TargetEstimate t;
      components::fill_target(t, m->hdr(), r.valid, r.x_px, r.y_px, r.area_px, r.confidence,
                              focal_length_px_);
      out_.publish(t);
      if (r.valid) {
        valid_metric_.set(static_cast<double>(++valid_));
        x_metric_.set(r.x_px);
        y_metric_.set(r.y_px);
      }
      area_metric_.set(r.area_px);
    }
  }

 private:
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
