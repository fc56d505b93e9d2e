// Receives Disparity samples and reports the latest one as metrics, prefixed by `prefix`.
#include <cmath>

#include "fovea/component.hpp"

namespace fovea::test {

class DisparitySink : public Component {
 public:
  static void declare(Declaration& d) {
    d.doc("Test sink: records the latest disparity estimate and its curve as metrics");
    d.input<msg::Disparity>("disparity", "estimates to record");
    d.param<std::string>("prefix").default_value("disparity").doc("prefix of the metric names");
  }
  void configure(Context& ctx) override {
    in_ = ctx.input<msg::Disparity>("disparity");
    const std::string p = ctx.param<std::string>("prefix");
    frames_ = ctx.metric(p + "_frames");
    disparity_px_ = ctx.metric(p + "_px");
    normalized_ = ctx.metric(p + "_normalized");
    confidence_ = ctx.metric(p + "_confidence");
    method_ = ctx.metric(p + "_method");
    channel_count_ = ctx.metric(p + "_channel_count");
    curve_finite_ = ctx.metric(p + "_curve_finite");
    curve_max_ = ctx.metric(p + "_curve_max");
    channel_first_px_ = ctx.metric(p + "_channel_first_px");
    channel_last_px_ = ctx.metric(p + "_channel_last_px");
    stamp_ns_ = ctx.metric(p + "_stamp_ns");
  }
  void step(const Trigger&) override {
    while (auto s = in_.take()) {
      const std::uint32_t n = std::min<std::uint32_t>(s->channel_count(), 512);
      int finite = 0;
      float best = -INFINITY;
      for (std::uint32_t i = 0; i < n; ++i) {
        if (!std::isfinite(s->curve()[i])) continue;
        ++finite;
        best = std::max(best, s->curve()[i]);
      }
      frames_.set(static_cast<double>(++count_));
      disparity_px_.set(s->disparity_px());
      normalized_.set(s->normalized());
      confidence_.set(s->confidence());
      method_.set(s->method());
      channel_count_.set(n);
      curve_finite_.set(finite);
      curve_max_.set(best);
      channel_first_px_.set(n > 0 ? s->channel_px()[0] : NAN);
      channel_last_px_.set(n > 0 ? s->channel_px()[n - 1] : NAN);
      stamp_ns_.set(static_cast<double>(s->hdr().stamp_ns()));
    }
  }

 private:
  Input<msg::Disparity> in_;
  Metric frames_, disparity_px_, normalized_, confidence_, method_, channel_count_, curve_finite_,
      curve_max_, channel_first_px_, channel_last_px_, stamp_ns_;
  std::uint64_t count_ = 0;
};

}  // namespace fovea::test

FOVEA_COMPONENT(fovea::test::DisparitySink, "test_disparity_sink")
