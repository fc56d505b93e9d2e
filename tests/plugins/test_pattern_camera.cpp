// A stand-in stereo camera for tests and the demo: publishes a known pattern at a fixed rate.
#include "fovea/component.hpp"
#include "pattern.hpp"

namespace fovea::test {

class PatternCamera : public Component {
 public:
  static void declare(Declaration& d) {
    d.doc("Test camera: a stereo pattern whose every row encodes the frame number");
    d.output<msg::StereoImage>("stereo", "the pattern, BGR8");
    d.param<double>("fps").default_value(30).unit("Hz").range(0.1, 2000).doc("frame rate");
    d.param<int>("width").default_value(640).unit("px").range(1, 640).doc("image width");
    d.param<int>("height").default_value(480).unit("px").range(1, 480).doc("image height");
    d.param<int>("frames").default_value(0).at_least(0).doc("stop publishing after this many frames (0: never)");
    d.periodic("fps");
  }
  void configure(Context& ctx) override {
    out_ = ctx.output<msg::StereoImage>("stereo");
    width_ = ctx.param<std::uint32_t>("width");
    height_ = ctx.param<std::uint32_t>("height");
    frames_ = ctx.param<std::uint64_t>("frames");
  }
  void step(const Trigger&) override {
    if (frames_ != 0 && sent_ >= frames_) return;
    auto loan = out_.loan();
    if (!loan) return;
    fill_pattern(*loan, sent_, width_, height_);
    loan->hdr().stamp_ns(0);  // stamped by the runtime with graph time at publish
    loan.publish();
    ++sent_;
  }

 private:
  Output<msg::StereoImage> out_;
  std::uint32_t width_ = 0, height_ = 0;
  std::uint64_t frames_ = 0, sent_ = 0;
};

}  // namespace fovea::test

FOVEA_COMPONENT(fovea::test::PatternCamera, "test_pattern_camera")
