// The `logpolar` component: StereoImage in, LogPolarStereoImage out, both eyes through one
// logpolar::Retina. The adapter only wraps the samples' arrays in cv::Mat headers (no copies,
// no allocation) and fills the geometry a reader needs to interpret the cells.
#include <atomic>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <string>
#include <thread>

#include "common/logpolar_io.hpp"
#include "fovea/component.hpp"
#include "logpolar/logpolar.hpp"

namespace fovea::logpolar {
namespace {

// Float cells of one eye in LogPolarStereoImage: 256 sectors x 160 rings x 3 channels.
constexpr std::size_t kCapacityFloats = 122880;

// The geometry travels as float; the retina is built from the float-rounded values so that a
// reader rebuilding it from the message (the disparity component does) gets the same tables.
double as_float(double v) { return static_cast<double>(static_cast<float>(v)); }

}  // namespace

// A second thread that runs one job at a time for the step: run() hands it over, wait() returns
// once it is done. The job is held by reference (no std::function, no allocation).
class EyeWorker {
 public:
  EyeWorker() : thread_([this](std::stop_token stop) { loop(stop); }) {}
  ~EyeWorker() {
    thread_.request_stop();
    state_.store(kStop);
    state_.notify_one();
  }
  template <class F>
  void run(F& job) noexcept {
    job_ = &job;
    call_ = [](void* f) { (*static_cast<F*>(f))(); };
    state_.store(kPosted, std::memory_order_release);
    state_.notify_one();
  }
  template <class F>
  void run(F&& job) noexcept = delete;  // the job must outlive wait()
  void wait() noexcept {
    for (int s = state_.load(std::memory_order_acquire); s != kDone;
         s = state_.load(std::memory_order_acquire)) {
      state_.wait(s, std::memory_order_acquire);
    }
    state_.store(kIdle, std::memory_order_relaxed);
  }

 private:
  static constexpr int kIdle = 0, kPosted = 1, kDone = 2, kStop = 3;
  void loop(std::stop_token stop) noexcept {
    for (;;) {
      int s = state_.load(std::memory_order_acquire);
      while (s != kPosted && s != kStop) {
        state_.wait(s, std::memory_order_acquire);
        s = state_.load(std::memory_order_acquire);
      }
      if (s == kStop || stop.stop_requested()) return;
      call_(job_);
      state_.store(kDone, std::memory_order_release);
      state_.notify_one();
    }
  }
  std::atomic<int> state_{kIdle};
  void* job_ = nullptr;
  void (*call_)(void*) = nullptr;
  std::jthread thread_;  // last: it starts once the rest is built
};

/// @system
/// name: logpolar
/// input_ports:
/// - stereo (fovea::msg::StereoImage)
/// output_ports:
/// - logpolar (fovea::msg::LogPolarStereoImage)
/// @endsystem
class LogPolarComponent : public Component {
 public:
  static void declare(Declaration& d) {
    d.doc("Log-polar retina: maps both eyes of a stereo pair to float log-polar cell maps");
    d.input<msg::StereoImage>("stereo", "stereo pair, BGR8 or MONO8");
    d.output<msg::LogPolarStereoImage>("logpolar",
                                       "cell means of both eyes and the retina geometry");
    d.param<int>("sectors").default_value(128).range(4, 256).doc("angular cells per ring");
    d.param<int>("rings").default_value(52).range(1, 159).doc(
        "logarithmic rings outside the fovea");
    d.param<double>("rho_min_px")
        .default_value(0.0)
        .unit("px")
        .range(0, 4096)
        .doc("fovea radius; 0 = 1 / (2 tan(pi / sectors))");
    d.param<double>("log_factor")
        .default_value(0.0)
        .range(0, 4)
        .doc("ratio of consecutive ring radii; 0 = 1 + 2 pi / sectors");
    d.param<double>("centre_x_px")
        .default_value(-1.0)
        .unit("px")
        .range(-1, 16383)
        .doc("retina centre; -1 = image centre");
    d.param<double>("centre_y_px")
        .default_value(-1.0)
        .unit("px")
        .range(-1, 16383)
        .doc("retina centre; -1 = image centre");
    d.param<int>("width_px")
        .default_value(0)
        .unit("px")
        .range(0, 16384)
        .doc("image size the tables are built for at configure (0: on the first frame; another "
             "size rebuilds them)");
    d.param<int>("height_px").default_value(0).unit("px").range(0, 16384).doc("see width_px");
    d.param<bool>("parallel_eyes")
        .default_value(false)
        .doc("map the right eye on a second thread of this component while the step maps the left");
    d.param<std::string>("encoding")
        .default_value("same")
        .choices({"same", "mono8"})
        .doc("cells as the input (BGR8 or MONO8), or grey");
  }

  void configure(Context& ctx) override {
    in_ = ctx.input<msg::StereoImage>("stereo");
    out_ = ctx.output<msg::LogPolarStereoImage>("logpolar");
    geometry_.sectors = ctx.param<int>("sectors");
    geometry_.rings = ctx.param<int>("rings");
    geometry_.rho_min_px = as_float(ctx.param<double>("rho_min_px"));
    geometry_.log_factor = as_float(ctx.param<double>("log_factor"));
    centre_x_px_ = as_float(ctx.param<double>("centre_x_px"));
    centre_y_px_ = as_float(ctx.param<double>("centre_y_px"));
    mono_ = ctx.param<std::string>("encoding") == "mono8";
    if (ctx.param<bool>("parallel_eyes")) worker_.emplace();
    // A 1 x 1 retina checks the geometry (throwing with the parameter's name and range) and
    // resolves the defaults (0 -> derived), which are then rounded to float as they travel.
    const Retina resolved(1, 1, geometry_, 0.0, 0.0);
    geometry_.rho_min_px = as_float(resolved.rho_min_px());
    geometry_.log_factor = as_float(resolved.log_factor());
    // The cell count does not depend on the image size.
    const Retina probe(1, 1, geometry_, 0.0, 0.0);
    const std::size_t worst = static_cast<std::size_t>(probe.cells()) * (mono_ ? 1 : 3);
    if (worst > kCapacityFloats) {
      throw std::invalid_argument(
          "sectors x rings = " + std::to_string(probe.sectors()) + " x " +
          std::to_string(probe.rings_total()) + " (" + std::to_string(probe.fovea_rings()) +
          " foveal + " + std::to_string(probe.log_rings()) + " logarithmic) needs " +
          std::to_string(worst) + " floats per eye, LogPolarStereoImage holds " +
          std::to_string(kCapacityFloats) + " (256 x 160 x 3); use fewer sectors or rings" +
          (mono_ ? "" : ", or encoding mono8"));
    }
    rejected_ = ctx.metric(std::string(ctx.name()) + "_rejected_frames");
    // Built here, on the runtime's thread, rather than in the first step: at nice 19 on a busy
    // machine that step got so little CPU that it was still building when the graph was asked to
    // stop, and the stop waited for it (malformed_test, 20 s, with both cores busy).
    const int w = ctx.param<int>("width_px"), h = ctx.param<int>("height_px");
    if (w > 0 && h > 0) build_tables(w, h);
  }

  void step(const Trigger&) override {
    auto image = in_.take_latest();
    if (!image) return;
    const std::uint32_t w = image->width();
    const std::uint32_t h = image->height();
    const int cn = image->encoding() == msg::ENCODING_BGR8 ? 3 : 1;
    if ((image->encoding() != msg::ENCODING_BGR8 && image->encoding() != msg::ENCODING_MONO8) ||
        w == 0 || h == 0 || static_cast<std::size_t>(w) * h * cn > image->left().size()) {
      rejected_.set(static_cast<double>(++rejected_count_));
      return;
    }
    // Tables for another size than they were built for (at configure, or on the first frame): a
    // centre outside the image throws here; the runtime counts it and keeps it as the last error.
    if (!retina_ || retina_->width_px() != static_cast<int>(w) ||
        retina_->height_px() != static_cast<int>(h)) {
      build_tables(static_cast<int>(w), static_cast<int>(h));
    }
    auto out = out_.loan();
    if (!out) return;
    const Retina& retina = *retina_;
    const int type = cn == 3 ? CV_8UC3 : CV_8UC1;
    // Headers over the loaned arrays: no copy. Mat wants non-const data, map() only reads.
    const cv::Mat left(static_cast<int>(h), static_cast<int>(w), type,
                       const_cast<std::uint8_t*>(image->left().data()));
    const cv::Mat right(static_cast<int>(h), static_cast<int>(w), type,
                        const_cast<std::uint8_t*>(image->right().data()));
    const bool grey_from_bgr = mono_ && cn == 3;
    const int out_type = (cn == 3 && !mono_) ? CV_32FC3 : CV_32FC1;
    cv::Mat left_cells(retina.map_size(), out_type, out->left().data());
    cv::Mat right_cells(retina.map_size(), out_type, out->right().data());
    // With parallel_eyes the two eyes are mapped at once, the right one on this component's
    // second thread (the hand-off is two atomic words, so it allocates nothing). Off by default:
    // on 2 cores it did not shorten the step (README).
    const auto map_eye = [&retina, grey_from_bgr](const cv::Mat& image, cv::Mat& colour,
                                                  cv::Mat& cells) {
      if (grey_from_bgr) {
        // Grey from the colour cell means (as disparity::Estimator does): the conversion runs
        // on 9,216 cells instead of 307,200 pixels, and mean and luma commute.
        retina.map(image, colour);
        cv::cvtColor(colour, cells, cv::COLOR_BGR2GRAY);
      } else {
        retina.map(image, cells);
      }
    };
    if (worker_) {
      auto right_eye = [&] { map_eye(right, right_bgr_, right_cells); };
      worker_->run(right_eye);
      map_eye(left, left_bgr_, left_cells);
      worker_->wait();
    } else {
      map_eye(left, left_bgr_, left_cells);
      map_eye(right, right_bgr_, right_cells);
    }
    out->hdr() = image->hdr();  // the source stamp and frame id: latency is traced end to end
    out->encoding(out_type == CV_32FC3 ? msg::ENCODING_BGR8 : msg::ENCODING_MONO8);
    components::fill_geometry(retina, out->geometry());  // the retina was built for w x h
    if (image.still_valid()) out.publish();
  }

 private:
  // Tables depend on the image size (a configure-time cost; steady state allocates nothing). A
  // centre outside the image throws, naming the parameter.
  void build_tables(int w, int h) {
    retina_.reset();
    retina_.emplace(w, h, geometry_, centre_x_px_, centre_y_px_);
    left_bgr_.create(retina_->map_size(), CV_32FC3);
    right_bgr_.create(retina_->map_size(), CV_32FC3);
  }

  Input<msg::StereoImage> in_;
  Output<msg::LogPolarStereoImage> out_;
  Geometry geometry_;
  double centre_x_px_ = -1.0;
  double centre_y_px_ = -1.0;
  bool mono_ = false;
  std::optional<Retina> retina_;
  std::optional<EyeWorker> worker_;
  cv::Mat left_bgr_, right_bgr_;  // colour maps before the grey conversion (encoding mono8)
  Metric rejected_;
  std::uint64_t rejected_count_ = 0;
};

}  // namespace fovea::logpolar

FOVEA_COMPONENT(fovea::logpolar::LogPolarComponent, "logpolar")
