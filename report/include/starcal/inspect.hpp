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
// Star labels beside their stars: each where it covers no earlier label and nothing in
// `keep_clear` (the legend), avoiding `spots` where it can, inside the view; a label that fits
// nowhere is not shown rather than drawn over another.
struct LabelRequest {
  std::string text;
  cv::Point2d star;  // view pixels
};
struct PlacedLabel {
  std::string text;
  cv::Point origin;  // of the text's baseline
  cv::Rect box;
  bool shown = false;
};
std::vector<PlacedLabel> placeLabels(const std::vector<LabelRequest>& labels, cv::Size view, double text_scale,
                                     const std::vector<cv::Rect>& keep_clear, const std::vector<cv::Rect>& spots = {});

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
