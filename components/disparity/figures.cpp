// Writes the pictures and tables of docs/ from the opencv-doc photographs:
//   fovea_vision_figures <opencv data dir> <output dir>
// logpolar_baboon.png (Cartesian | log-polar | inverse-mapped), sweep_<photo>.png/.csv (report
// Fig. 3.4 / 3.6), timing.png/.csv (Fig. 3.7).
#include <cstdio>
#include <exception>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "disparity/experiments.hpp"
#include "logpolar/logpolar.hpp"

namespace {

cv::Mat load(const std::string& dir, const std::string& name) {
  cv::Mat image = cv::imread(dir + "/" + name, cv::IMREAD_COLOR);
  if (image.empty()) throw std::runtime_error("cannot read " + dir + "/" + name);
  return image;
}

void write(const std::string& path, const cv::Mat& image) {
  if (!cv::imwrite(path, image)) throw std::runtime_error("cannot write " + path);
  std::printf("wrote %s\n", path.c_str());
}

cv::Mat labelled(const cv::Mat& image, const std::string& label) {
  cv::Mat out;
  cv::copyMakeBorder(image, out, 30, 0, 0, 0, cv::BORDER_CONSTANT, cv::Scalar::all(255));
  cv::putText(out, label, {8, 21}, cv::FONT_HERSHEY_SIMPLEX, 0.6, cv::Scalar::all(20), 1,
              cv::LINE_AA);
  return out;
}

void retina_figure(const std::string& data, const std::string& out_dir) {
  cv::Mat image = load(data, "baboon.jpg");
  cv::resize(image, image, {640, 480}, 0, 0, cv::INTER_AREA);
  const fovea::logpolar::Retina retina(640, 480);
  cv::Mat map;
  cv::Mat back;
  retina.map(image, map);
  retina.inverse(map, back);
  cv::Mat map8;
  cv::Mat back8;
  map.convertTo(map8, CV_8UC3);
  back.convertTo(back8, CV_8UC3);
  // The map is rings x sectors (72 x 128); shown 4x, rings (xi) downwards, sectors (eta) across.
  cv::Mat map_big;
  cv::resize(map8, map_big, {map8.cols * 4, map8.rows * 4}, 0, 0, cv::INTER_NEAREST);
  cv::Mat map_panel(480, map_big.cols, CV_8UC3, cv::Scalar::all(255));
  map_big.copyTo(map_panel(cv::Rect(0, (480 - map_big.rows) / 2, map_big.cols, map_big.rows)));
  const std::string caption = "log-polar " + std::to_string(retina.rings_total()) + " rings x " +
                              std::to_string(retina.sectors()) + " sectors (x4)";
  cv::Mat row;
  cv::hconcat(std::vector<cv::Mat>{labelled(image, "Cartesian 640 x 480"),
                                   labelled(map_panel, caption), labelled(back8, "inverse-mapped")},
              row);
  write(out_dir + "/logpolar_baboon.png", row);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: %s <opencv data dir> <output dir>\n", argv[0]);
    return 2;
  }
  cv::setNumThreads(1);  // timings on one core, as the benchmarks
  try {
    const std::string data = argv[1];
    const std::string out = argv[2];
    retina_figure(data, out);
    for (const char* name : {"building.jpg", "fruits.jpg", "baboon.jpg"}) {
      const std::string stem = std::string(name).substr(0, std::string(name).find('.'));
      const auto rows = fovea::disparity::disparity_sweep(load(data, name), -100, 100, 1);
      fovea::disparity::write_sweep_csv(rows, out + "/sweep_" + stem + ".csv");
      fovea::disparity::write_sweep_png(
          rows, std::string(name) + ", 640 x 480, right = left shifted by d, 60 channels",
          out + "/sweep_" + stem + ".png");
      std::printf("wrote %s/sweep_%s.png\n", out.c_str(), stem.c_str());
    }
    const auto timing = fovea::disparity::disparity_timing(load(data, "fruits.jpg"), 500);
    fovea::disparity::write_timing_csv(timing, out + "/timing.csv");
    fovea::disparity::write_timing_png(timing, "fruits.jpg 640 x 480: map both views + match",
                                       out + "/timing.png");
    std::printf("wrote %s/timing.png\n", out.c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
  return 0;
}
