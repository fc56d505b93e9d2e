// Publishes 640x480 BGR8 stereo images by loan, stamped with CLOCK_MONOTONIC just before publish.
#include "bench_stamp.hpp"
#include "fovea/component.hpp"

namespace fovea::bench {

class ImageSource : public Component {
 public:
  static void declare(Declaration& d) {
    d.doc("Benchmark source: loaned 640x480 BGR8 stereo images stamped with CLOCK_MONOTONIC");
    d.output<msg::StereoImage>("stereo", "images");
    d.param<double>("rate_hz").default_value(100).unit("Hz").range(1, 1000).doc("publish rate");
    d.param<int>("frames").default_value(300).range(1, 1000000).doc("frames to publish");
    d.periodic("rate_hz", Declaration::Pacing::kWallClock);
  }
  void configure(Context& ctx) override {
    out_ = ctx.output<msg::StereoImage>("stereo");
    frames_ = ctx.param<int>("frames");
  }
  void step(const Trigger&) override {
    if (sent_ >= frames_) return;
    auto loan = out_.loan();
    if (!loan) return;
    loan->width(640);
    loan->height(480);
    loan->encoding(msg::ENCODING_BGR8);
    loan->hdr().stamp_ns(monotonic_ns());
    loan.publish();
    ++sent_;
  }

 private:
  Output<msg::StereoImage> out_;
  int frames_ = 0, sent_ = 0;
};

}  // namespace fovea::bench

FOVEA_COMPONENT(fovea::bench::ImageSource, "bench_image_source")
