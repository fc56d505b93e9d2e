// Receives stereo images, checks the test pattern and reports what it saw as metrics.
#include <algorithm>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <thread>
#include <vector>

#include "fovea/component.hpp"
#include "pattern.hpp"

namespace fovea::test {

// True when `p` lies in a mapping of a Fast DDS data-sharing segment, that is, when the sample is
// read in place from the writer's pool (zero copy) rather than from a copy on the reader's heap.
inline bool in_data_sharing_segment(const void* p) {
  const auto addr = reinterpret_cast<std::uintptr_t>(p);
  std::ifstream maps("/proc/self/maps");
  std::string line;
  while (std::getline(maps, line)) {
    if (line.find("fast_datasharing") == std::string::npos) continue;
    std::uintptr_t lo = 0, hi = 0;
    if (std::sscanf(line.c_str(), "%lx-%lx", &lo, &hi) == 2 && addr >= lo && addr < hi) return true;
  }
  return false;
}

class ImageSink : public Component {
 public:
  static void declare(Declaration& d) {
    d.doc("Test sink: counts stereo images, checks the pattern, measures transport latency");
    d.input<msg::StereoImage>("stereo", "images to check");
    d.param<bool>("check").default_value(true).doc("verify the test pattern of every frame");
    d.param<std::string>("prefix").default_value("sink").doc("prefix of this sink's metric names");
    d.param<double>("work_ms").default_value(0).unit("ms").range(0, 1000).doc("time spent on each frame (a slow reader)");
    d.param<bool>("newest_only")
        .default_value(false)
        .doc("read only the newest frame of each step (take_latest)");
  }
  void configure(Context& ctx) override {
    in_ = ctx.input<msg::StereoImage>("stereo");
    check_ = ctx.param<bool>("check");
    newest_only_ = ctx.param<bool>("newest_only");
    work_ = std::chrono::microseconds(static_cast<long>(ctx.param<double>("work_ms") * 1000));
    const std::string prefix = ctx.param<std::string>("prefix");
    frames_metric_ = ctx.metric(prefix + "_frames");
    corrupt_metric_ = ctx.metric(prefix + "_corrupt");
    latency_metric_ = ctx.metric(prefix + "_latency_us_median");
    zero_copy_metric_ = ctx.metric(prefix + "_zero_copy");
    overwritten_metric_ = ctx.metric(prefix + "_overwritten");
    bad_pattern_metric_ = ctx.metric(prefix + "_bad_pattern");
    clock_ = &ctx.clock();
    latencies_.reserve(1 << 16);
  }
  void step(const Trigger&) override {
    for (auto s = newest_only_ ? in_.take_latest() : in_.take(); s;
         s = newest_only_ ? Sample<msg::StereoImage>() : in_.take()) {
      const std::int64_t now = clock_->now_ns();
      if (frames_ == 0) zero_copy_metric_.set(in_data_sharing_segment(&*s) ? 1 : 0);
      // A slow reader holds the loan while it works; the pattern is checked after the work, when an
      // overwritten sample would show.
      const std::uint64_t seq_at_take = s->hdr().seq();
      if (work_.count() > 0) std::this_thread::sleep_for(work_);
      // The pattern must still be the one of the sequence number seen at take time.
      const bool whole = !check_ || (s->hdr().seq() == seq_at_take && check_pattern(*s, seq_at_take));
      const bool valid = s.still_valid();
      if (!whole || !valid) ++corrupt_;
      if (!valid) ++overwritten_;
      if (!whole) ++bad_pattern_;
      ++frames_;
      if (latencies_.size() < latencies_.capacity()) {
        latencies_.push_back(static_cast<double>(now - s->hdr().stamp_ns()) / 1e3);
      }
    }
    frames_metric_.set(static_cast<double>(frames_));
    corrupt_metric_.set(static_cast<double>(corrupt_));
    overwritten_metric_.set(static_cast<double>(overwritten_));
    bad_pattern_metric_.set(static_cast<double>(bad_pattern_));
  }
  void deactivate() override {
    if (latencies_.empty()) return;
    auto mid = latencies_.begin() + static_cast<std::ptrdiff_t>(latencies_.size() / 2);
    std::nth_element(latencies_.begin(), mid, latencies_.end());
    latency_metric_.set(*mid);
  }

 private:
  Input<msg::StereoImage> in_;
  bool newest_only_ = false;
  bool check_ = true;
  std::chrono::microseconds work_{0};
  const Clock* clock_ = nullptr;
  std::uint64_t frames_ = 0, corrupt_ = 0;
  std::vector<double> latencies_;
  Metric frames_metric_, corrupt_metric_, latency_metric_, zero_copy_metric_, overwritten_metric_,
      bad_pattern_metric_;
  std::uint64_t overwritten_ = 0, bad_pattern_ = 0;
};

}  // namespace fovea::test

FOVEA_COMPONENT(fovea::test::ImageSink, "test_image_sink")
