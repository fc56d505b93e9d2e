// A stand-in stereo camera with a known disparity: a photograph as the left view and the same
// photograph translated by shift_px as the right view (x_right = x_left - shift_px, so the true
// disparity is +shift_px in the Middlebury convention), as disparity::disparity_sweep builds it.
#include <cstring>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "fovea/component.hpp"

namespace fovea::test {

class ShiftedImage : public Component {
 public:
  static void declare(Declaration& d) {
    d.doc("Test camera: a photograph and the same photograph shifted by shift_px");
    d.output<msg::StereoImage>("stereo", "left = photograph, right = left shifted");
    d.param<std::string>("image").doc("photograph file (any format OpenCV reads)");
    d.param<double>("shift_px")
        .default_value(0)
        .unit("px")
        .range(-320, 320)
        .doc("true disparity: x_right = x_left - shift_px");
    d.param<std::string>("encoding")
        .default_value("bgr8")
        .choices({"bgr8", "mono8"})
        .doc("pixel encoding");
    d.param<int>("width").default_value(640).unit("px").range(16, 640).doc("image width");
    d.param<int>("height").default_value(480).unit("px").range(16, 480).doc("image height");
    d.param<double>("fps").default_value(20).unit("Hz").range(0.1, 1000).doc("frame rate");
    d.param<int>("frames").default_value(0).at_least(0).doc("stop after this many (0: never)");
    d.param<int>("stamp_base_ns")
        .default_value(0)
        .at_least(0)
        .doc("frame k is stamped stamp_base_ns + k; 0 = graph time at publish");
    d.periodic("fps");
  }
  void configure(Context& ctx) override {
    out_ = ctx.output<msg::StereoImage>("stereo");
    const std::string file = ctx.param<std::string>("image");
    cv::Mat image = cv::imread(file, cv::IMREAD_COLOR);
    if (image.empty()) throw std::runtime_error("cannot read image '" + file + "'");
    const cv::Size size(ctx.param<int>("width"), ctx.param<int>("height"));
    cv::resize(image, left_, size, 0, 0, cv::INTER_AREA);
    mono_ = ctx.param<std::string>("encoding") == "mono8";
    if (mono_) cv::cvtColor(left_, left_, cv::COLOR_BGR2GRAY);
    const double d = ctx.param<double>("shift_px");
    const cv::Mat shift = (cv::Mat_<double>(2, 3) << 1, 0, -d, 0, 1, 0);
    cv::warpAffine(left_, right_, shift, size, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    frames_ = ctx.param<std::uint64_t>("frames");
    stamp_base_ns_ = ctx.param<std::int64_t>("stamp_base_ns");
  }
  void step(const Trigger&) override {
    if (frames_ != 0 && sent_ >= frames_) return;
    auto loan = out_.loan();
    if (!loan) return;
    loan->width(static_cast<std::uint32_t>(left_.cols));
    loan->height(static_cast<std::uint32_t>(left_.rows));
    loan->encoding(mono_ ? msg::ENCODING_MONO8 : msg::ENCODING_BGR8);
    const std::size_t bytes = left_.total() * left_.elemSize();
    std::memcpy(loan->left().data(), left_.data, bytes);
    std::memcpy(loan->right().data(), right_.data, bytes);
    loan->hdr().stamp_ns(stamp_base_ns_ > 0 ? stamp_base_ns_ + static_cast<std::int64_t>(sent_)
                                            : 0);
    loan.publish();
    ++sent_;
  }

 private:
  Output<msg::StereoImage> out_;
  cv::Mat left_, right_;
  bool mono_ = false;
  std::uint64_t frames_ = 0, sent_ = 0;
  std::int64_t stamp_base_ns_ = 0;
};

}  // namespace fovea::test

FOVEA_COMPONENT(fovea::test::ShiftedImage, "test_shifted_image")
