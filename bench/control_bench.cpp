// Per-frame cost of the cores behind the control components (zdf, optical_flow, centroid, tracker,
// vergence) at the default geometry (640 x 480 eyes, 128 sectors x 72 rings), on frames rendered by
// the simulated head fixating the baboon of static.xml while it pans at 4 deg/s, so the flow sees
// motion. BM_VergenceTrackingFrame is the whole vergence + tracking graph's per-frame work on one
// core, without the log-polar mapping and the disparity (another branch): issue 5 asks for
// >= 500 stereo pairs/s, i.e. <= 2 ms per frame for all of it. BM_WholeGraphFrame adds what the
// logpolar and disparity components do (both BGR eyes mapped, NCC disparity on the grey maps) and
// the adapters' BGR -> grey channel mean, and the patch tracker that guides the centroid
// (centroid::Guide): the whole graph's work per stereo pair, one thread, with target=centroid.
// BM_PatchGraphFrame is the default graph's (target=patch).
#include <benchmark/benchmark.h>

#include <opencv2/imgproc.hpp>
#include <vector>

#include "centroid/centroid.hpp"
#include "centroid/guide.hpp"
#include "disparity/disparity.hpp"
#include "hal/sim/head_kinematics.hpp"
#include "hal/sim/sim_head.hpp"
#include "logpolar/logpolar.hpp"
#include "lowpass/lowpass.hpp"
#include "optical_flow/optical_flow.hpp"
#include "patch_tracker/patch_tracker.hpp"
#include "tracker/tracker.hpp"
#include "vergence/vergence.hpp"
#include "zdf/zdf.hpp"

namespace {

using namespace fovea;

constexpr int kFrames = 8;
constexpr std::int64_t kPeriodNs = 33'333'333;

struct Frames {
  logpolar::Retina retina{640, 480};
  std::vector<cv::Mat> left, right;          // grey maps, CV_32FC1
  std::vector<cv::Mat> left_bgr, right_bgr;  // the rendered eyes, CV_8UC3
  cv::Mat mask;                              // ZDF mask of the first pair
};

const Frames& frames() {
  static const Frames f = [] {
    Frames f;
    hal::sim::SimHeadConfig c;
    c.scenario_path = FOVEA_SOURCE_DIR "/hal/sim/scenarios/static.xml";
    const auto fix = hal::sim::HeadKinematics(c.geometry).fixation({0, 0, 1.0});
    c.servo.initial_position_deg = fix.joints_deg;
    hal::sim::SimHead head(c);
    head.motors().command_velocity(hal::Joint::pan, 4.0, 0);
    hal::StereoFrame frame;
    cv::Mat grey;
    for (int k = 0; k < kFrames; ++k) {
      const std::int64_t t = k * kPeriodNs;
      head.motors().update(t);
      head.motors().command_velocity(hal::Joint::pan, 4.0, t);  // keeps the watchdog fed
      head.camera().grab(t, frame);
      f.left_bgr.push_back(frame.left.clone());
      f.right_bgr.push_back(frame.right.clone());
      for (auto [image, maps] :
           {std::pair{&frame.left, &f.left}, std::pair{&frame.right, &f.right}}) {
        cv::cvtColor(*image, grey, cv::COLOR_BGR2GRAY);
        cv::Mat map;
        f.retina.map(grey, map);
        maps->push_back(map);
      }
    }
    zdf::Config zc;
    zc.min_neighbours = 1;
    zdf::Filter(f.retina, zc).apply(f.left[0], f.right[0], f.mask);
    return f;
  }();
  return f;
}

void BM_Zdf(benchmark::State& state) {
  const Frames& f = frames();
  zdf::Config c;
  c.min_neighbours = 1;
  zdf::Filter filter(f.retina, c);
  cv::Mat mask;
  int k = 0;
  for (auto _ : state) {
    filter.apply(f.left[k], f.right[k], mask);
    benchmark::DoNotOptimize(mask.data);
    k = (k + 1) % kFrames;
  }
  state.counters["marked"] = filter.marked_cells();
}

void BM_OpticalFlow(benchmark::State& state) {
  const Frames& f = frames();
  optical_flow::NormalFlow flow(f.retina, optical_flow::Config{});
  int k = 0;
  optical_flow::Velocity v;
  for (auto _ : state) {
    flow.update(f.left[k], f.right[k], kPeriodNs);
    v = flow.estimate(f.mask);
    benchmark::DoNotOptimize(v);
    k = (k + 1) % kFrames;
  }
  state.counters["cells_used"] = v.cells;
}

void BM_Centroid(benchmark::State& state) {
  const Frames& f = frames();
  centroid::Centroid c(f.retina, centroid::Config{});
  for (auto _ : state) {
    auto r = c.compute(f.mask);
    benchmark::DoNotOptimize(r);
  }
}

// As config/sim_tracking.xml (target=centroid) configures it: the extent of the largest cluster.
centroid::Config extent_config() {
  centroid::Config config;
  config.estimate = centroid::Estimate::extent;
  config.cluster_dilation_cells = 3;
  config.extent_trim_cells = 6;
  return config;
}

void BM_CentroidExtent(benchmark::State& state) {
  const Frames& f = frames();
  centroid::Centroid c(f.retina, extent_config());
  for (auto _ : state) {
    auto r = c.compute(f.mask);
    benchmark::DoNotOptimize(r);
  }
}

// The same with the caches flushed before each call (16 MB touched), as between frames in a graph.
void BM_CentroidExtentCold(benchmark::State& state) {
  const Frames& f = frames();
  centroid::Centroid c(f.retina, extent_config());
  std::vector<std::uint8_t> flush(16 << 20, 1);
  for (auto _ : state) {
    state.PauseTiming();
    for (std::size_t i = 0; i < flush.size(); i += 64)
      flush[i] = static_cast<std::uint8_t>(flush[i] + 1);
    benchmark::ClobberMemory();
    state.ResumeTiming();
    auto r = c.compute(f.mask);
    benchmark::DoNotOptimize(r);
  }
}

void BM_Tracker(benchmark::State& state) {
  tracker::Tracker t(tracker::Config{});
  std::int64_t now = 0;
  for (auto _ : state) {
    tracker::Observation o;
    o.image_stamp_ns = now;
    o.target_valid = o.flow_valid = true;
    o.centroid_x_px = 3.0;
    o.flow_x_px_s = 10.0;
    t.observe(o);
    auto cmd = t.command(tracker::Gaze{}, now + 5'000'000);
    benchmark::DoNotOptimize(cmd);
    now += kPeriodNs;
  }
}

// What the tracker component hands its core for one frame: the centroid and the flow.
tracker::Observation observation(std::int64_t now, bool valid, double x_px, double y_px,
                                 const optical_flow::Velocity& v) {
  tracker::Observation o;
  o.image_stamp_ns = now;
  o.target_valid = valid;
  o.centroid_x_px = x_px;
  o.centroid_y_px = y_px;
  o.flow_valid = v.valid;
  o.flow_x_px_s = v.x_px_s;
  o.flow_y_px_s = v.y_px_s;
  return o;
}

void BM_VergenceTrackingFrame(benchmark::State& state) {
  const Frames& f = frames();
  zdf::Config zc;
  zc.min_neighbours = 1;
  zdf::Filter filter(f.retina, zc);
  optical_flow::NormalFlow flow(f.retina, optical_flow::Config{});
  centroid::Centroid centroid(f.retina, centroid::Config{});
  tracker::Tracker track(tracker::Config{});
  vergence::Controller verge(vergence::Config{});
  cv::Mat mask, previous_mask = f.mask.clone();
  std::int64_t now = 0;
  int k = 0;
  for (auto _ : state) {
    flow.update(f.left[k], f.right[k], kPeriodNs);
    const auto v =
        flow.estimate(previous_mask);  // the previous frame's mask, as the component does
    filter.apply(f.left[k], f.right[k], mask);
    const auto c = centroid.compute(mask);
    track.observe(observation(now, c.valid, c.x_px, c.y_px, v));
    auto cmd = track.command(tracker::Gaze{}, now);
    auto vc = verge.update(0.001, 11.0, 0.0, kPeriodNs);
    benchmark::DoNotOptimize(cmd);
    benchmark::DoNotOptimize(vc);
    std::swap(mask, previous_mask);
    now += kPeriodNs;
    k = (k + 1) % kFrames;
  }
  state.counters["pairs_per_s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

// The BGR -> grey channel mean of the zdf and optical_flow adapters (components/common).
void grey_of(const cv::Mat& bgr_map, cv::Mat& grey) {
  const float* in = bgr_map.ptr<float>();
  float* out = grey.ptr<float>();
  for (int i = 0; i < grey.rows * grey.cols; ++i)
    out[i] = (in[3 * i] + in[3 * i + 1] + in[3 * i + 2]) / 3.0f;
}

void BM_WholeGraphFrame(benchmark::State& state) {
  const Frames& f = frames();
  const logpolar::Retina& retina = f.retina;
  disparity::Estimator disparity(640, 480);
  zdf::Config zc;
  zc.min_neighbours = 1;
  zdf::Filter filter(retina, zc);
  optical_flow::NormalFlow flow(retina, optical_flow::Config{});
  centroid::Centroid centroid(retina, centroid::Config{});
  centroid::Guide guide(centroid::GuideConfig{});
  patch_tracker::PatchTracker patch{patch_tracker::Config{}};
  patch.track(f.left_bgr[0], f.right_bgr[0]);  // the template, from the first pair
  lowpass::LowPass lp_x(0.03), lp_y(0.03);
  tracker::Tracker track(tracker::Config{});
  vergence::Controller verge(vergence::Config{});
  cv::Mat left_bgr, right_bgr;  // logpolar's output (the loan)
  cv::Mat left(retina.map_size(), CV_32FC1), right(retina.map_size(), CV_32FC1);
  cv::Mat left_flow(retina.map_size(), CV_32FC1), right_flow(retina.map_size(), CV_32FC1);
  cv::Mat mask, previous_mask = f.mask.clone();
  std::int64_t now = 0;
  int k = 0;
  for (auto _ : state) {
    retina.map(f.left_bgr[k], left_bgr);  // logpolar
    retina.map(f.right_bgr[k], right_bgr);
    grey_of(left_bgr, left);  // disparity's and zdf's grey maps
    grey_of(right_bgr, right);
    const auto& d = disparity.estimate_maps(left, right);
    auto vc = verge.update(d.disparity_norm, 11.0, 0.0, kPeriodNs);
    grey_of(left_bgr, left_flow);  // optical_flow converts its own copy too
    grey_of(right_bgr, right_flow);
    flow.update(left_flow, right_flow, kPeriodNs);
    const auto v = flow.estimate(previous_mask);
    filter.apply(left, right, mask);
    const auto c = centroid.compute(mask);
    const auto p = patch.track(f.left_bgr[k], f.right_bgr[k]);
    const centroid::TargetPx zdf{c.valid, c.x_px, c.y_px, c.area_px, c.confidence};
    const centroid::TargetPx guided{p.valid, p.x_px, p.y_px, 0.0, p.score};
    const centroid::TargetPx& chosen =
        guide.choose(zdf, guided) == centroid::Source::guide ? guided : zdf;
    benchmark::DoNotOptimize(v);  // the flow is measured for watching; the tracker does not read it
    track.observe(observation(now, chosen.valid, lp_x.update(chosen.x_px, kPeriodNs),
                              lp_y.update(chosen.y_px, kPeriodNs), optical_flow::Velocity{}));
    auto cmd = track.command(tracker::Gaze{}, now);
    benchmark::DoNotOptimize(cmd);
    benchmark::DoNotOptimize(vc);
    std::swap(mask, previous_mask);
    now += kPeriodNs;
    k = (k + 1) % kFrames;
  }
  state.counters["pairs_per_s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

// The default graph's work per pair (config/sim_tracking.xml, target=patch): both BGR eyes mapped,
// NCC disparity on the grey maps and vergence; the patch tracker on both BGR eyes and the tracker.
// No zero-disparity filter, flow or centroid: that graph runs them only for target=centroid.
void BM_PatchGraphFrame(benchmark::State& state) {
  const Frames& f = frames();
  const logpolar::Retina& retina = f.retina;
  disparity::Estimator disparity(640, 480);
  patch_tracker::PatchTracker patch{patch_tracker::Config{}};
  patch.track(f.left_bgr[0], f.right_bgr[0]);  // the template, from the first pair
  tracker::Tracker track(tracker::Config{});
  vergence::Controller verge(vergence::Config{});
  cv::Mat left_bgr, right_bgr;
  cv::Mat left(retina.map_size(), CV_32FC1), right(retina.map_size(), CV_32FC1);
  std::int64_t now = 0;
  int k = 0;
  for (auto _ : state) {
    retina.map(f.left_bgr[k], left_bgr);
    retina.map(f.right_bgr[k], right_bgr);
    grey_of(left_bgr, left);
    grey_of(right_bgr, right);
    const auto& d = disparity.estimate_maps(left, right);
    auto vc = verge.update(d.disparity_norm, 11.0, 0.0, kPeriodNs);
    const auto p = patch.track(f.left_bgr[k], f.right_bgr[k]);
    track.observe(observation(now, p.valid, p.x_px, p.y_px, optical_flow::Velocity{}));
    auto cmd = track.command(tracker::Gaze{}, now);
    benchmark::DoNotOptimize(cmd);
    benchmark::DoNotOptimize(vc);
    now += kPeriodNs;
    k = (k + 1) % kFrames;
  }
  state.counters["pairs_per_s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

BENCHMARK(BM_Zdf)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_OpticalFlow)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Centroid)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_CentroidExtent)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_CentroidExtentCold)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Tracker)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_VergenceTrackingFrame)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_WholeGraphFrame)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_PatchGraphFrame)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
