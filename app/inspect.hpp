#pragma once
// A display view of a frame: asinh-stretched 8-bit with spots, identifications, truth and
// distortion drawn on it. Works on any image, rendered or not.
#include <opencv2/core.hpp>
#include <vector>

#include "starcal/catalog.hpp"
#include "starcal/image_io.hpp"
#include "starcal/types.hpp"

namespace starcal::cli {

struct FrameOverlay {
  const SpotList* spots = nullptr;
  const Identification* identification = nullptr;
  const FrameTruth* truth = nullptr;
  const StarCatalog* catalog = nullptr;            // names of identified stars
  const CameraModel* distortion_camera = nullptr;  // draws its distortion as arrows (x10)
};

// `scale` < 1 shrinks the view (the overlay is drawn at the output resolution).
cv::Mat inspectionView(const Image& image, const FrameOverlay& overlay, double scale = 1.0);
std::vector<unsigned char> encodePng(const cv::Mat& bgr);
void writeInspection(const std::string& path, const cv::Mat& bgr);

}  // namespace starcal::cli
