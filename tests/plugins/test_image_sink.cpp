// Receives stereo images, checks the test pattern and reports what it saw as metrics.
#include <algorithm>
#include <vector>

#include "fovea/component.hpp"
#include "pattern.hpp"

namespace fovea::test {

class ImageSink : public Component {
 public:
  static void declare(Declaration& d) {
    d.doc("Test sink: counts stereo images, checks the pattern, measures transport latency");
    d.input<msg::StereoImage>("stereo", "images to check");
    d.param<bool>("check").default_value(true).doc("verify the test pattern of every frame");
    d.param<std::string>("prefix").default_value("sink").doc("prefix of this sink's metric names");
  }
  void configure(Context& ctx) override {
    in_ = ctx.input<msg::StereoImage>("stereo");
    check_ = ctx.param<bool>("check");
    const std::string prefix = ctx.param<std::string>("prefix");
    frames_metric_ = ctx.metric(prefix + "_frames");
    corrupt_metric_ = ctx.metric(prefix + "_corrupt");
    latency_metric_ = ctx.metric(prefix + "_latency_us_median");
    clock_ = &ctx.clock();
    latencies_.reserve(1 << 16);
  }
  void step(const Trigger&) override {
    while (auto s = in_.take()) {
      const std::int64_t now = clock_->now_ns();
      const bool whole = !check_ || check_pattern(*s, s->hdr().seq());
      if (!whole || !s.still_valid()) ++corrupt_;
      ++frames_;
      if (latencies_.size() < latencies_.capacity()) {
        latencies_.push_back(static_cast<double>(now - s->hdr().stamp_ns()) / 1e3);
      }
    }
    frames_metric_.set(static_cast<double>(frames_));
    corrupt_metric_.set(static_cast<double>(corrupt_));
  }
  void deactivate() override {
    if (latencies_.empty()) return;
    auto mid = latencies_.begin() + static_cast<std::ptrdiff_t>(latencies_.size() / 2);
    std::nth_element(latencies_.begin(), mid, latencies_.end());
    latency_metric_.set(*mid);
  }

 private:
  Input<msg::StereoImage> in_;
  bool check_ = true;
  const Clock* clock_ = nullptr;
  std::uint64_t frames_ = 0, corrupt_ = 0;
  std::vector<double> latencies_;
  Metric frames_metric_, corrupt_metric_, latency_metric_;
};

}  // namespace fovea::test

FOVEA_COMPONENT(fovea::test::ImageSink, "test_image_sink")
