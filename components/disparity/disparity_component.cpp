// The `disparity` component: LogPolarStereoImage in, Disparity out, through
// disparity::Estimator::estimate_maps on the received cell maps (no re-mapping). The estimator's
// retina is rebuilt from the message's geometry when it changes, so it meets the sender's cells.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <optional>
#include <string>

#include "disparity/disparity.hpp"
#include "fovea/component.hpp"

namespace fovea::disparity {
namespace {

// Channels the Disparity message can carry (channel_px[512], curve[512]).
constexpr int kMaxChannels = 512;

Method method_of(const std::string& name) {
  if (name == "ssd1") return Method::kSsd1;
  if (name == "ssd3") return Method::kSsd3;
  return Method::kNcc;  // the declaration's choices leave only "ncc"
}

std::uint8_t wire_method(Method m) {
  switch (m) {
    case Method::kSsd1:
      return msg::METHOD_SSD1;
    case Method::kSsd3:
      return msg::METHOD_SSD3;
    case Method::kNcc:
      break;
  }
  return msg::METHOD_NCC;
}

bool same_geometry(const msg::RetinaGeometry& a, const msg::RetinaGeometry& b) {
  return a.source_width() == b.source_width() && a.source_height() == b.source_height() &&
         a.center_x() == b.center_x() && a.center_y() == b.center_y() &&
         a.sectors() == b.sectors() && a.rings() == b.rings() &&
         a.fovea_rings() == b.fovea_rings() && a.rho_min_px() == b.rho_min_px() &&
         a.log_factor() == b.log_factor();
}

}  // namespace

/// @system
/// name: disparity
/// input_ports:
/// - logpolar (fovea::msg::LogPolarStereoImage)
/// output_ports:
/// - disparity (fovea::msg::Disparity)
/// @endsystem
class DisparityComponent : public Component {
 public:
  static void declare(Declaration& d) {
    d.doc("Disparity channels: horizontal disparity of what the eyes fixate, from log-polar maps");
    d.input<msg::LogPolarStereoImage>("logpolar", "log-polar cell maps of both eyes");
    d.output<msg::Disparity>("disparity", "estimate, confidence and the whole channel curve");
    d.param<std::string>("method")
        .default_value("ncc")
        .choices({"ncc", "ssd1", "ssd3"})
        .doc("matching measure (ssd3 needs BGR8 cells, else it runs as ssd1)");
    d.param<int>("channels")
        .default_value(60)
        .range(2, kMaxChannels)
        .doc("disparity channels over [min_disparity_px, max_disparity_px]");
    d.param<double>("min_disparity_px")
        .default_value(-100.0)
        .unit("px")
        .range(-4096, 4096)
        .doc("first channel");
    d.param<double>("max_disparity_px")
        .default_value(100.0)
        .unit("px")
        .range(-4096, 4096)
        .doc("last channel, > min_disparity_px");
    d.param<int>("refine_radius_px")
        .default_value(2)
        .unit("px")
        .range(0, 64)
        .doc("integer disparities scored around the coarse peak; 0 = parabola on channels");
    d.param<double>("min_match_fraction")
        .default_value(0.5)
        .range(0, 1)
        .doc("skip channels matching less than this fraction of the best one's weight");
    d.param<double>("fovea_window_px")
        .default_value(0.0)
        .unit("px")
        .at_least(0)
        .doc("match only cells nearer than this to the centre; 0 = all");
    d.param<double>("eccentricity_sigma_px")
        .default_value(0.0)
        .unit("px")
        .at_least(0)
        .doc("weight cells by exp(-rho^2 / 2 sigma^2); 0 = uniform");
    d.param<int>("coarse_cell_stride")
        .default_value(8)
        .range(1, 64)
        .doc("coarse pass on every n-th cell; the refinement uses all");
  }

  void configure(Context& ctx) override {
    in_ = ctx.input<msg::LogPolarStereoImage>("logpolar");
    out_ = ctx.output<msg::Disparity>("disparity");
    config_.method = method_of(ctx.param<std::string>("method"));
    config_.channels = ctx.param<int>("channels");
    config_.min_disparity_px = ctx.param<double>("min_disparity_px");
    config_.max_disparity_px = ctx.param<double>("max_disparity_px");
    config_.refine_radius_px = ctx.param<int>("refine_radius_px");
    config_.min_match_fraction = ctx.param<double>("min_match_fraction");
    config_.fovea_window_px = ctx.param<double>("fovea_window_px");
    config_.eccentricity_sigma_px = ctx.param<double>("eccentricity_sigma_px");
    config_.coarse_cell_stride = ctx.param<int>("coarse_cell_stride");
    if (!(config_.max_disparity_px > config_.min_disparity_px)) {
      throw std::invalid_argument(
          "max_disparity_px = " + format_param(ParamValue(config_.max_disparity_px)) +
          " must be greater than min_disparity_px = " +
          format_param(ParamValue(config_.min_disparity_px)));
    }
    rejected_ = ctx.metric(std::string(ctx.name()) + "_rejected_frames");
  }

  void step(const Trigger&) override {
    auto in = in_.take_latest();
    if (!in) return;
    const msg::RetinaGeometry& g = in->geometry();
    const int cn = in->encoding() == msg::ENCODING_BGR8 ? 3 : 1;
    const std::size_t floats = static_cast<std::size_t>(g.sectors()) *
                               (static_cast<std::size_t>(g.fovea_rings()) + g.rings()) * cn;
    if ((in->encoding() != msg::ENCODING_BGR8 && in->encoding() != msg::ENCODING_MONO8) ||
        floats == 0 || floats > in->left().size()) {
      rejected_.set(static_cast<double>(++rejected_count_));
      return;
    }
    if (!estimator_ || !same_geometry(g, geometry_)) rebuild(g);
    const Estimator& e = *estimator_;
    const logpolar::Retina& retina = e.retina();
    if (retina.sectors() != static_cast<int>(g.sectors()) ||
        retina.fovea_rings() != static_cast<int>(g.fovea_rings()) ||
        retina.log_rings() != static_cast<int>(g.rings())) {
      // The sender's retina is not the one its geometry describes: the cells cannot be matched.
      rejected_.set(static_cast<double>(++rejected_count_));
      return;
    }
    auto out = out_.loan();
    if (!out) return;
    const int type = cn == 3 ? CV_32FC3 : CV_32FC1;
    // Headers over the loaned arrays: no copy. Mat wants non-const data, estimate_maps only reads.
    const cv::Mat left(retina.map_size(), type, const_cast<float*>(in->left().data()));
    const cv::Mat right(retina.map_size(), type, const_cast<float*>(in->right().data()));
    const Result& r = estimator_->estimate_maps(left, right);

    out->hdr() = in->hdr();  // the camera's stamp: latency is traced end to end
    // MONO8 cells leave SSD3 nothing but grey: the estimator then runs SSD1, and says so here.
    out->method(cn == 1 && config_.method == Method::kSsd3 ? msg::METHOD_SSD1
                                                           : wire_method(config_.method));
    // An invalid estimate (textureless view, nothing matched) goes out with confidence 0, so a
    // vergence controller holds instead of waiting for a sample that does not come.
    out->disparity_px(r.valid ? r.disparity_px : 0.0f);
    out->normalized(r.valid ? r.disparity_norm : 0.0f);
    out->confidence(r.valid ? r.confidence : 0.0f);
    const int n = e.channels();
    out->channel_count(static_cast<std::uint32_t>(n));
    std::copy_n(r.channel_disparity_px.data(), n, out->channel_px().data());
    std::copy_n(r.similarity.data(), n, out->curve().data());
    if (in.still_valid()) out.publish();
  }

 private:
  void rebuild(const msg::RetinaGeometry& g) {
    // A configure-time cost (tables for every channel), paid on the first sample and when the
    // sender's geometry changes. Bad geometry throws naming the field; the runtime counts it.
    config_.geometry.sectors = static_cast<int>(g.sectors());
    config_.geometry.rings = static_cast<int>(g.rings());
    config_.geometry.rho_min_px = g.rho_min_px();
    config_.geometry.log_factor = g.log_factor();
    estimator_.reset();
    estimator_.emplace(static_cast<int>(g.source_width()), static_cast<int>(g.source_height()),
                       config_, g.center_x(), g.center_y());
    geometry_ = g;
  }

  Input<msg::LogPolarStereoImage> in_;
  Output<msg::Disparity> out_;
  Config config_;
  msg::RetinaGeometry geometry_;
  std::optional<Estimator> estimator_;
  Metric rejected_;
  std::uint64_t rejected_count_ = 0;
};

}  // namespace fovea::disparity

FOVEA_COMPONENT(fovea::disparity::DisparityComponent, "disparity")
