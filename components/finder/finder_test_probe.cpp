// Test plug-in for finder_component_test (built outside the plug-in folder, loaded by the test):
// answers each stereo pair with a TargetEstimate stamped like it (valid or not, as a tracking
// scheme that holds or has lost its target), and records the candidates it receives as metrics.
#include <string>

#include "fovea/component.hpp"

namespace fovea::finder {

class FinderTestProbe : public Component {
 public:
  static void declare(Declaration& d) {
    d.doc("Test probe for the finder: a stand-in tracking scheme and a candidate recorder");
    d.input<msg::StereoImage>("stereo", "pairs to answer with an estimate");
    d.input<msg::TargetCandidate>("candidate", "candidates to record");
    d.output<msg::TargetEstimate>("target", "one estimate per pair, valid as the parameter says");
    d.param<bool>("valid").default_value(false).doc("the estimates' valid flag");
  }
  void configure(Context& ctx) override {
    stereo_ = ctx.input<msg::StereoImage>("stereo");
    candidate_ = ctx.input<msg::TargetCandidate>("candidate");
    target_ = ctx.output<msg::TargetEstimate>("target");
    valid_ = ctx.param<bool>("valid");
    pairs_metric_ = ctx.metric("probe_pairs");
    candidates_metric_ = ctx.metric("probe_candidates");
    valid_metric_ = ctx.metric("probe_candidate_valid");
    stamp_metric_ = ctx.metric("probe_candidate_stamp_ns");
    disparity_metric_ = ctx.metric("probe_candidate_disparity_px");
    x_metric_ = ctx.metric("probe_candidate_x_px");
    area_metric_ = ctx.metric("probe_candidate_area_px");
  }
  void step(const Trigger&) override {
    while (auto pair = stereo_.take()) {
      msg::TargetEstimate t;
      t.hdr().stamp_ns(pair->hdr().stamp_ns());
      t.valid(valid_);
      t.confidence(valid_ ? 1.0f : 0.0f);
      target_.publish(t);
      pairs_metric_.set(static_cast<double>(++pairs_));
    }
    while (auto c = candidate_.take()) {
      candidates_metric_.set(static_cast<double>(++candidates_));
      valid_metric_.set(c->valid() ? 1.0 : 0.0);
      stamp_metric_.set(static_cast<double>(c->hdr().stamp_ns()));
      disparity_metric_.set(c->disparity_px());
      x_metric_.set(c->x_px());
      area_metric_.set(c->area_px());
    }
  }

 private:
  Input<msg::StereoImage> stereo_;
  Input<msg::TargetCandidate> candidate_;
  Output<msg::TargetEstimate> target_;
  bool valid_ = false;
  std::uint64_t pairs_ = 0, candidates_ = 0;
  Metric pairs_metric_, candidates_metric_, valid_metric_, stamp_metric_, disparity_metric_,
      x_metric_, area_metric_;
};

}  // namespace fovea::finder

FOVEA_COMPONENT(fovea::finder::FinderTestProbe, "test_finder_probe")
