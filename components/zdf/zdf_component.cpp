// zdf: the zero-disparity filter (zdf.hpp) on ports: LogPolarStereoImage in, LogPolarMask out,
// one mask per image, stamped like it. The Retina (and with it the filter's tables) is rebuilt
// from the sample's RetinaGeometry when that changes, so the filter always reads the cells with
// the geometry they were made with; that rebuild allocates, steady-state frames do not.
#include <memory>
#include <string>

#include "common/logpolar_io.hpp"
#include "fovea/component.hpp"
#include "zdf/zdf.hpp"

namespace fovea::zdf {

class ZdfComponent : public Component {
 public:
  static void declare(Declaration& d) {
    const Config c;
    d.doc(
        "Zero-disparity filter (report section 4.1): cells where both eyes see the same vertical "
        "edge");
    d.input<msg::LogPolarStereoImage>("logpolar",
                                      "verged log-polar stereo pair (BGR8 or MONO8 cells)");
    d.output<msg::LogPolarMask>("mask",
                                "255 = zero disparity; same geometry and stamp as the input");
    d.param<double>("quality_threshold")
        .default_value(c.quality_threshold)
        .unit("grey/px")
        .range(0, 10000)
        .doc("Q of eq. 4.2: both eyes' |dI/dx| must exceed it (a vertical edge)");
    d.param<double>("similarity_s0")
        .default_value(c.similarity_s0)
        .unit("grey/px")
        .range(0, 10000)
        .doc("s0 = S(1) of eq. 4.4-4.5: largest allowed |dIL/dx - dIR/dx|, at the centre");
    d.param<std::string>("profile")
        .default_value("linear")
        .choices({"linear", "exponential"})
        .doc(
            "how S falls with the ring: linear to 2 s0 / (rings + 1), or exp(-(ring) / "
            "decay_rings)");
    d.param<double>("decay_rings")
        .default_value(c.decay_rings)
        .unit("rings")
        .range(0.001, 1e6)
        .doc("decay length of the exponential profile");
    d.param<double>("min_orientation_ratio")
        .default_value(c.min_orientation_ratio)
        .range(0, 100)
        .doc(
            "both eyes' |dI/dx| must reach this times |dI/dy| (0 = off): near-horizontal edges "
            "match at any disparity");
    d.param<int>("min_neighbours")
        .default_value(c.min_neighbours)
        .unit("cells")
        .range(0, 8)
        .doc("drop cells with fewer marked 8-neighbours (0 = off)");
    d.param<bool>("close").default_value(c.close).doc("3 x 3 closing after the neighbour test");
  }

  void configure(Context& ctx) override {
    in_ = ctx.input<msg::LogPolarStereoImage>("logpolar");
    out_ = ctx.output<msg::LogPolarMask>("mask");
    config_.quality_threshold = ctx.param<double>("quality_threshold");
    config_.similarity_s0 = ctx.param<double>("similarity_s0");
    config_.profile = ctx.param<std::string>("profile") == "exponential"
                          ? SimilarityProfile::exponential
                          : SimilarityProfile::linear;
    config_.decay_rings = ctx.param<double>("decay_rings");
    config_.min_neighbours = ctx.param<int>("min_neighbours");
    config_.min_orientation_ratio = ctx.param<double>("min_orientation_ratio");
    config_.close = ctx.param<bool>("close");
    // Checks the parameters now, on a default retina, so a bad value stops the graph from starting.
    const logpolar::Retina probe(64, 48);
    const Filter check(probe, config_);
    ctx_ = &ctx;
    const std::string prefix(ctx.name());
    marked_metric_ = ctx.metric(prefix + "_marked_cells");
    rejected_metric_ = ctx.metric(prefix + "_rejected_frames");
  }

  void step(const Trigger&) override {
    while (auto s = in_.take_latest()) {
      if (!ready_for(s->geometry())) {
        rejected_metric_.set(static_cast<double>(++rejected_));
        continue;
      }
      if (!maps_.read(*s)) {
        rejected_metric_.set(static_cast<double>(++rejected_));
        continue;
      }
      auto out = out_.loan();
      if (!out) continue;
      const cv::Size size = retina_->map_size();
      // The filter writes the mask straight into the loan: apply() keeps a Mat of the right size.
      cv::Mat mask(size, CV_8UC1, out->cells().data());
      const bool ok = filter_->apply(maps_.left(), maps_.right(), mask);
      if (!ok || !s.still_valid()) {
        rejected_metric_.set(static_cast<double>(++rejected_));
        continue;  // the loan is discarded
      }
      out->hdr() = s->hdr();  // stamp, delivery and frame of the source image (seq: at publish)

      out->geometry(s->geometry());
      out->marked_cells(static_cast<std::uint32_t>(filter_->marked_cells()));
      out.publish();
      marked_metric_.set(filter_->marked_cells());
    }
  }

 private:
  // Rebuilds retina and filter for a new geometry; false (counted, logged once per geometry) when
  // the geometry is unusable.
  bool ready_for(const msg::RetinaGeometry& g) {
    if (retina_ && components::same_geometry(g, geometry_)) return true;
    if (bad_geometry_ && components::same_geometry(g, bad_)) return false;
    try {
      filter_.reset();
      retina_ = components::retina_for(g, msg::LogPolarMask().cells().size());
      filter_ = std::make_unique<Filter>(*retina_, config_);
      maps_.allocate(*retina_);
      geometry_ = g;
      bad_geometry_ = false;
      return true;
    } catch (const std::exception& e) {
      retina_.reset();
      bad_ = g;
      bad_geometry_ = true;
      ctx_->log(std::string("zdf: ") + e.what());
      return false;
    }
  }

  Context* ctx_ = nullptr;
  Input<msg::LogPolarStereoImage> in_;
  Output<msg::LogPolarMask> out_;
  Config config_;
  std::unique_ptr<logpolar::Retina> retina_;
  std::unique_ptr<Filter> filter_;  // refers to *retina_
  components::GreyMaps maps_;
  msg::RetinaGeometry geometry_, bad_;
  bool bad_geometry_ = false;
  std::uint64_t rejected_ = 0;
  Metric marked_metric_, rejected_metric_;
};

}  // namespace fovea::zdf

FOVEA_COMPONENT(fovea::zdf::ZdfComponent, "zdf")
