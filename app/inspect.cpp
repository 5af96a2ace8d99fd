#include "inspect.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "starcal/detect.hpp"
#include "starcal/error.hpp"
#include "starcal/image_io.hpp"

namespace starcal::cli {
namespace {

cv::Point2d at(double x, double y, double scale) { return {(x + 0.5) * scale - 0.5, (y + 0.5) * scale - 0.5}; }

// asinh stretch: faint stars visible, bright ones not burnt out; background maps to black.
cv::Mat stretched(const Image& image) {
  const BackgroundModel background = estimateBackground(image, 64);
  std::vector<float> levels = background.level, noises = background.noise;
  std::nth_element(levels.begin(), levels.begin() + levels.size() / 2, levels.end());
  std::nth_element(noises.begin(), noises.begin() + noises.size() / 2, noises.end());
  const double level = levels[levels.size() / 2];
  const double softening = std::max(3.0 * noises[noises.size() / 2], 1e-6);
  const float peak = *std::max_element(image.pixels.begin(), image.pixels.end());
  const double top = std::asinh(std::max(1.0, (peak - level) / softening));
  cv::Mat grey(image.height, image.width, CV_8UC1);
  for (int y = 0; y < image.height; ++y) {
    auto* row = grey.ptr<unsigned char>(y);
    for (int x = 0; x < image.width; ++x) {
      const double v = std::asinh(std::max(0.0, (image.at(x, y) - level) / softening)) / top;
      row[x] = static_cast<unsigned char>(std::clamp(255.0 * v, 0.0, 255.0));
    }
  }
  return grey;
}

}  // namespace

cv::Mat inspectionView(const Image& image, const FrameOverlay& overlay, double scale) {
  cv::Mat grey = stretched(image);
  if (scale != 1.0) cv::resize(grey, grey, cv::Size(), scale, scale, scale < 1.0 ? cv::INTER_AREA : cv::INTER_NEAREST);
  cv::Mat view;
  cv::cvtColor(grey, view, cv::COLOR_GRAY2BGR);
  const double text_scale = std::clamp(0.35 * std::max(scale, 0.6), 0.3, 0.6);
  if (overlay.distortion_camera) {
    const CameraModel& c = *overlay.distortion_camera;
    for (int gy = 1; gy < 8; ++gy) {
      for (int gx = 1; gx < 8; ++gx) {
        const Eigen::Vector2d ideal_px(gx * c.width_px / 8.0, gy * c.height_px / 8.0);
        const Eigen::Vector2d principal(c.cx_mm, c.cy_mm);
        const Eigen::Vector2d ideal_mm = mmFromPixel(c, ideal_px) - principal;
        const Eigen::Vector2d distorted_px = pixelFromMm(c, distortedFromIdeal(c, ideal_mm) + principal);
        const Eigen::Vector2d tip = ideal_px + 10.0 * (distorted_px - ideal_px);
        cv::arrowedLine(view, at(ideal_px.x(), ideal_px.y(), scale), at(tip.x(), tip.y(), scale), {255, 200, 0}, 1,
                        cv::LINE_AA, 0, 0.15);
      }
    }
  }
  if (overlay.truth) {
    for (const auto& star : overlay.truth->stars) {
      if (!star.on_detector || star.mag > 7.5) continue;
      cv::drawMarker(view, at(star.x_px, star.y_px, scale), {60, 60, 255}, cv::MARKER_CROSS, 7, 1, cv::LINE_AA);
    }
  }
  if (overlay.spots) {
    for (const auto& spot : overlay.spots->spots) {
      cv::circle(view, at(spot.x_px, spot.y_px, scale), std::max(4, static_cast<int>(7 * scale)),
                 spot.saturated ? cv::Scalar(0, 140, 255) : cv::Scalar(80, 220, 80), 1, cv::LINE_AA);
    }
  }
  if (overlay.identification && overlay.identification->solved) {
    for (const auto& match : overlay.identification->matches) {
      std::string label = "HR " + std::to_string(match.catalog_id);
      if (overlay.catalog) {
        const int index = overlay.catalog->indexOfHr(match.catalog_id);
        if (index >= 0 && !overlay.catalog->stars()[index].name.empty()) label += " " + overlay.catalog->stars()[index].name;
      }
      const cv::Point2d p = at(match.x_px, match.y_px, scale);
      cv::putText(view, label, {static_cast<int>(p.x) + 6, static_cast<int>(p.y) - 4}, cv::FONT_HERSHEY_SIMPLEX,
                  text_scale, {0, 230, 255}, 1, cv::LINE_AA);
    }
  }
  return view;
}

std::vector<unsigned char> encodePng(const cv::Mat& bgr) {
  std::vector<unsigned char> bytes;
  if (!cv::imencode(".png", bgr, bytes)) throw InputError("cannot encode PNG");
  return bytes;
}

void writeInspection(const std::string& path, const cv::Mat& bgr) {
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  std::vector<std::uint8_t> pixels(rgb.data, rgb.data + rgb.total() * 3);
  writeImageRgb8(path, rgb.cols, rgb.rows, pixels);
}

}  // namespace starcal::cli
