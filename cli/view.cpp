// fovea view TOPIC --out FILE.png: one sample of an image topic as a picture. A stereo pair side
// by side (or, with --blend, the report's blended pair: both eyes averaged, sharp where they
// fixate); a log-polar pair with its Cartesian back-projection; a ZDF mask, back-projected, over
// the left image of another topic (--over) or alone.
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <iostream>
#include <memory>
#include <mutex>

#include "commands.hpp"
#include "fovea/msg/cdr.hpp"
#include "fovea/msg/messages.hpp"
#include "logpolar/logpolar.hpp"
#include "topic_tools.hpp"

namespace fovea::cli::topic_tools {
namespace {

// The first sample of `topic` (a publisher must exist already), or empty after `wait_s`.
std::vector<std::uint8_t> one_sample(observe::Observer& observer, const observe::TopicInfo& info,
                                     double wait_s) {
  std::mutex mutex;
  std::vector<std::uint8_t> bytes;
  auto reader = observer.subscribe(info.name, info.type, {.reliable = false, .depth = 1},
                                   [&](const observe::Sample& s) {
                                     std::lock_guard lock(mutex);
                                     if (bytes.empty()) bytes.assign(s.cdr.begin(), s.cdr.end());
                                   });
  wait_until(
      [&] {
        std::lock_guard lock(mutex);
        return !bytes.empty();
      },
      wait_s);
  reader.reset();
  return bytes;
}

template <class T>
std::unique_ptr<T> decode(const std::vector<std::uint8_t>& bytes, const std::string& topic) {
  auto value = std::make_unique<T>();
  if (!msg::from_cdr(bytes, *value)) {
    throw std::runtime_error("a sample of '" + topic + "' does not decode as " +
                             std::string(msg::MessageTraits<T>::name));
  }
  return value;
}

template <class Image>
std::pair<cv::Mat, cv::Mat> eyes(const Image& s, const std::string& topic) {
  const int w = static_cast<int>(s.width()), h = static_cast<int>(s.height());
  const int channels = s.encoding() == msg::ENCODING_MONO8 ? 1 : 3;
  if (w <= 0 || h <= 0 || static_cast<std::size_t>(w) * h * channels > s.left().size()) {
    throw std::runtime_error("the image on '" + topic + "' has an impossible size " +
                             std::to_string(w) + "x" + std::to_string(h));
  }
  const int type = channels == 1 ? CV_8UC1 : CV_8UC3;
  cv::Mat left(h, w, type, const_cast<std::uint8_t*>(s.left().data()));
  cv::Mat right(h, w, type, const_cast<std::uint8_t*>(s.right().data()));
  cv::Mat l, r;
  if (channels == 1) {
    cv::cvtColor(left, l, cv::COLOR_GRAY2BGR);
    cv::cvtColor(right, r, cv::COLOR_GRAY2BGR);
  } else {
    l = left.clone();
    r = right.clone();
  }
  return {l, r};
}

cv::Mat side_by_side(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat out;
  cv::hconcat(a, b, out);
  return out;
}

logpolar::Retina retina_of(const msg::RetinaGeometry& g, const std::string& topic) {
  logpolar::Geometry geometry;
  geometry.sectors = static_cast<int>(g.sectors());
  geometry.rings = static_cast<int>(g.rings());
  geometry.rho_min_px = g.rho_min_px();
  geometry.log_factor = g.log_factor();
  try {
    logpolar::Retina retina(static_cast<int>(g.source_width()), static_cast<int>(g.source_height()),
                            geometry, g.center_x(), g.center_y());
    if (retina.fovea_rings() != static_cast<int>(g.fovea_rings())) {
      throw std::invalid_argument("fovea_rings " + std::to_string(g.fovea_rings()) +
                                  " where the geometry gives " +
                                  std::to_string(retina.fovea_rings()));
    }
    return retina;
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error("the retina geometry on '" + topic + "' is not valid: " + e.what());
  }
}

// A log-polar map (rings x sectors floats, 1 or 3 channels) as an 8-bit BGR picture.
cv::Mat map_picture(const float* cells, const logpolar::Retina& retina, int channels) {
  const cv::Mat map(retina.rings_total(), retina.sectors(), channels == 1 ? CV_32FC1 : CV_32FC3,
                    const_cast<float*>(cells));
  cv::Mat bytes;
  map.convertTo(bytes, channels == 1 ? CV_8UC1 : CV_8UC3);
  if (channels == 1) cv::cvtColor(bytes, bytes, cv::COLOR_GRAY2BGR);
  return bytes;
}

cv::Mat view_logpolar(const msg::LogPolarStereoImage& s, const std::string& topic) {
  const auto retina = retina_of(s.geometry(), topic);
  const int channels = s.encoding() == msg::ENCODING_MONO8 ? 1 : 3;
  if (static_cast<std::size_t>(retina.cells()) * channels > s.left().size()) {
    throw std::runtime_error("the log-polar pair on '" + topic +
                             "' has more cells than its arrays hold");
  }
  const cv::Mat lmap = map_picture(s.left().data(), retina, channels);
  const cv::Mat rmap = map_picture(s.right().data(), retina, channels);
  cv::Mat lback, rback;
  if (!retina.inverse(lmap, lback) || !retina.inverse(rmap, rback)) {
    throw std::runtime_error("cannot back-project the log-polar pair on '" + topic + "'");
  }
  // Top: the Cartesian back-projections; below: the maps themselves (ring down, sector across),
  // scaled to the width of an eye.
  const cv::Mat top = side_by_side(lback, rback);
  const double scale = static_cast<double>(lback.cols) / lmap.cols;
  cv::Mat lbig, rbig;
  cv::resize(lmap, lbig, {}, scale, scale, cv::INTER_NEAREST);
  cv::resize(rmap, rbig, {}, scale, scale, cv::INTER_NEAREST);
  cv::Mat out;
  cv::vconcat(top, side_by_side(lbig, rbig), out);
  return out;
}

cv::Mat view_mask(const msg::LogPolarMask& m, const cv::Mat* over, const std::string& topic) {
  const auto retina = retina_of(m.geometry(), topic);
  if (static_cast<std::size_t>(retina.cells()) > m.cells().size()) {
    throw std::runtime_error("the mask on '" + topic + "' has more cells than its array holds");
  }
  const cv::Mat map(retina.rings_total(), retina.sectors(), CV_8UC1,
                    const_cast<std::uint8_t*>(m.cells().data()));
  cv::Mat back;
  if (!retina.inverse(map, back))
    throw std::runtime_error("cannot back-project the mask on '" + topic + "'");
  cv::Mat picture;
  if (over != nullptr) {
    if (over->size() != back.size()) {
      throw std::runtime_error("the image given by --over is " + std::to_string(over->cols) + "x" +
                               std::to_string(over->rows) + ", the mask's retina " +
                               std::to_string(back.cols) + "x" + std::to_string(back.rows));
    }
    picture = over->clone();
  } else {
    picture = cv::Mat(back.size(), CV_8UC3, cv::Scalar(40, 40, 40));
  }
  // Marked cells in red, half transparent over the image.
  cv::Mat red(picture.size(), CV_8UC3, cv::Scalar(0, 0, 255)), blended;
  cv::addWeighted(picture, 0.5, red, 0.5, 0, blended);
  blended.copyTo(picture, back > 127);
  return picture;
}

const std::string kStereo(msg::MessageTraits<msg::StereoImage>::name);
const std::string kStereoHD(msg::MessageTraits<msg::StereoImageHD>::name);
const std::string kLogPolar(msg::MessageTraits<msg::LogPolarStereoImage>::name);
const std::string kMask(msg::MessageTraits<msg::LogPolarMask>::name);

}  // namespace

int view(int domain, const std::string& topic, const std::string& out, bool blend,
         const std::string& over, double wait_s, const std::string& security) {
  block_shutdown_signals();
  observe::Observer observer({.domain = domain, .name = "fovea/view", .profiles_file = "", .discovery_server = ""},
                            observe::ObserverSecurity(security));
  const auto info = wait_for_topic(observer, topic, wait_s);
  if (!info) {
    std::cerr << "fovea view: " << missing_topic(observer, topic, domain, wait_s) << "\n";
    return 1;
  }
  if (info->type != kStereo && info->type != kStereoHD && info->type != kLogPolar &&
      info->type != kMask) {
    std::cerr << "fovea view: '" << topic << "' carries " << info->type << "; view shows "
              << kStereo << ", " << kStereoHD << ", " << kLogPolar << " and " << kMask << "\n";
    return 2;
  }
  if (!over.empty() && info->type != kMask) {
    std::cerr << "fovea view: --over is for a mask topic (" << kMask << "); '" << topic
              << "' carries " << info->type << "\n";
    return 2;
  }
  if (blend && info->type != kStereo && info->type != kStereoHD) {
    std::cerr << "fovea view: --blend is for a stereo pair; '" << topic << "' carries "
              << info->type << "\n";
    return 2;
  }
  const auto bytes = one_sample(observer, *info, wait_s);
  if (bytes.empty()) {
    std::cerr << "fovea view: no sample of '" << topic << "' within " << wait_s << " s\n";
    return 1;
  }
  cv::Mat picture;
  if (info->type == kStereo || info->type == kStereoHD) {
    auto [l, r] = info->type == kStereo ? eyes(*decode<msg::StereoImage>(bytes, topic), topic)
                                        : eyes(*decode<msg::StereoImageHD>(bytes, topic), topic);
    if (blend) {
      cv::addWeighted(l, 0.5, r, 0.5, 0, picture);
    } else {
      picture = side_by_side(l, r);
    }
  } else if (info->type == kLogPolar) {
    picture = view_logpolar(*decode<msg::LogPolarStereoImage>(bytes, topic), topic);
  } else {
    const auto mask = decode<msg::LogPolarMask>(bytes, topic);
    cv::Mat image;
    if (!over.empty()) {
      const auto image_info = wait_for_topic(observer, over, wait_s);
      if (!image_info || image_info->type != kStereo) {
        std::cerr << "fovea view: --over needs a topic of " << kStereo << ": "
                  << (image_info ? "'" + over + "' carries " + image_info->type
                                 : missing_topic(observer, over, domain, wait_s))
                  << "\n";
        return 1;
      }
      const auto image_bytes = one_sample(observer, *image_info, wait_s);
      if (image_bytes.empty()) {
        std::cerr << "fovea view: no sample of '" << over << "' within " << wait_s << " s\n";
        return 1;
      }
      image = eyes(*decode<msg::StereoImage>(image_bytes, over), over).first;
    }
    picture = view_mask(*mask, image.empty() ? nullptr : &image, topic);
  }
  try {
    if (!cv::imwrite(out, picture)) throw std::runtime_error("");
  } catch (const std::exception&) {
    std::cerr << "fovea view: cannot write " << out << " (a .png path in a folder that exists)\n";
    return 1;
  }
  std::cout << "wrote " << out << " (" << picture.cols << "x" << picture.rows
            << ") from a sample of " << info->type << " on '" << topic << "'\n";
  return 0;
}

}  // namespace fovea::cli::topic_tools
