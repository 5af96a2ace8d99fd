#pragma once
// A display view of a frame: asinh-stretched 8-bit with spots, identifications, truth and
// distortion drawn on it. Works on any image, rendered or not.
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "starcal/catalog.hpp"
#include "starcal/image_io.hpp"
#include "starcal/types.hpp"

namespace starcal {

struct FrameOverlay {
  const SpotList* spots = nullptr;
  const Identification* identification = nullptr;
  const FrameTruth* truth = nullptr;
  const StarCatalog* catalog = nullptr;            // names of identified stars
  const CameraModel* distortion_camera = nullptr;  // draws its distortion as arrows (x10)
};

// `scale` < 1 shrinks the view (the overlay is drawn at the output resolution).
cv::Mat inspectionView(const Image& image, const FrameOverlay& overlay, double scale = 1.0);
// What the view shows, in words (a caption for the report).
std::string overlayLegend(const FrameOverlay& overlay);
std::vector<unsigned char> encodePng(const cv::Mat& bgr);
void writeInspection(const std::string& path, const cv::Mat& bgr);

// `starcal inspect`: a frame with the sidecars given, or else those beside it (when present).
struct InspectRequest {
  std::string frame;
  std::string spots, id, truth;  // explicit sidecars (must exist)
  std::string catalog;           // star names for identified stars
  bool distortion_arrows = false;
  double scale = 1.0;
};
struct Inspection {
  cv::Mat view;
  std::string legend;        // what the view shows
  bool has_overlay = false;  // false: no sidecar was found, the view shows the image only
};
Inspection inspectFrame(const InspectRequest& request);

}  // namespace starcal
