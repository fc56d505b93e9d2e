// Records the transport latency of each stereo image: CLOCK_MONOTONIC at take minus the stamp.
#include <algorithm>
#include <vector>

#include "bench_stamp.hpp"
#include "fovea/component.hpp"

namespace fovea::bench {

class ImageSink : public Component {
 public:
  static void declare(Declaration& d) {
    d.doc("Benchmark sink: per-hop latency of stereo images (median and p99 as metrics)");
    d.input<msg::StereoImage>("stereo", "images");
    d.param<int>("skip").default_value(20).at_least(0).doc("first frames not measured (discovery, warm-up)");
  }
  void configure(Context& ctx) override {
    in_ = ctx.input<msg::StereoImage>("stereo");
    skip_ = ctx.param<int>("skip");
    frames_ = ctx.metric("bench_frames");
    median_ = ctx.metric("bench_latency_us_median");
    p99_ = ctx.metric("bench_latency_us_p99");
    latencies_.reserve(1 << 20);
  }
  void step(const Trigger&) override {
    while (auto s = in_.take()) {
      const double us = static_cast<double>(monotonic_ns() - s->hdr().stamp_ns()) / 1e3;
      if (seen_++ >= skip_ && latencies_.size() < latencies_.capacity()) latencies_.push_back(us);
    }
    frames_.set(static_cast<double>(seen_));
  }
  void deactivate() override {
    if (latencies_.empty()) return;
    std::sort(latencies_.begin(), latencies_.end());
    median_.set(latencies_[latencies_.size() / 2]);
    p99_.set(latencies_[std::min(latencies_.size() - 1, latencies_.size() * 99 / 100)]);
  }

 private:
  Input<msg::StereoImage> in_;
  int skip_ = 0;
  long seen_ = 0;
  std::vector<double> latencies_;
  Metric frames_, median_, p99_;
};

}  // namespace fovea::bench

FOVEA_COMPONENT(fovea::bench::ImageSink, "bench_image_sink")
