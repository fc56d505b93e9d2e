// lowpass: the first-order low-pass filter (lowpass.hpp) on a TargetEstimate, as the report's
// CLowPassFilter on the centroid: centroid x, y and the angles made from it are smoothed, with
// dt from the stamps; everything else passes through. One output per input, stamped like it. An
// invalid estimate is passed on (centroid held at the last filtered value) and clears the filter,
// so a target that reappears elsewhere starts from where it is seen, not dragged from the old one.
#include <string>

#include "fovea/component.hpp"
#include "lowpass/lowpass.hpp"

namespace fovea::lowpass {

class LowPassComponent : public Component {
 public:
  static void declare(Declaration& d) {
    d.doc("First-order low-pass of the target centroid (report section 4.2, CLowPassFilter)");
    d.input<msg::TargetEstimate>("target", "target estimates to smooth");
    d.output<msg::TargetEstimate>("filtered", "the same with centroid and angles low-passed");
    d.param<double>("time_constant_s")
        .default_value(0.05)
        .unit("s")
        .range(0, 10000)
        .doc("time constant tau of y' = (x - y) / tau; 0 passes the input through");
  }

  void configure(Context& ctx) override {
    in_ = ctx.input<msg::TargetEstimate>("target");
    out_ = ctx.output<msg::TargetEstimate>("filtered");
    const double tau_s = ctx.param<double>("time_constant_s");
    for (LowPass& f : filters_) f = LowPass(tau_s);
  }

  void step(const Trigger&) override {
    while (auto t = in_.take()) {
      msg::TargetEstimate out = *t;
      const std::int64_t stamp_ns = t->hdr().stamp_ns();
      if (!t->valid()) {
        for (LowPass& f : filters_) f.clear();
        if (has_last_) set(out, last_);
      } else {
        const std::int64_t dt_ns = filters_[0].initialised() ? stamp_ns - last_stamp_ns_ : 0;
        const double in[4] = {t->centroid_x_px(), t->centroid_y_px(), t->azimuth_deg(),
                              t->elevation_deg()};
        for (int i = 0; i < 4; ++i) last_[i] = filters_[i].update(in[i], dt_ns);
        has_last_ = true;
        set(out, last_);
      }
      last_stamp_ns_ = stamp_ns;
      out_.publish(out);
    }
  }

 private:
  static void set(msg::TargetEstimate& t, const double (&v)[4]) noexcept {
    t.centroid_x_px(static_cast<float>(v[0]));
    t.centroid_y_px(static_cast<float>(v[1]));
    t.azimuth_deg(static_cast<float>(v[2]));
    t.elevation_deg(static_cast<float>(v[3]));
  }

  Input<msg::TargetEstimate> in_;
  Output<msg::TargetEstimate> out_;
  LowPass filters_[4] = {LowPass(0), LowPass(0), LowPass(0),
                         LowPass(0)};  // x, y, azimuth, elevation
  double last_[4] = {0, 0, 0, 0};
  bool has_last_ = false;
  std::int64_t last_stamp_ns_ = 0;
};

}  // namespace fovea::lowpass

FOVEA_COMPONENT(fovea::lowpass::LowPassComponent, "lowpass")
