#include "starcal/inspect.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <optional>
#include <opencv2/imgproc.hpp>

#include "starcal/deep_catalog.hpp"
#include "starcal/detect.hpp"
#include "starcal/error.hpp"
#include "starcal/identify.hpp"
#include "starcal/files.hpp"
#include "starcal/image_io.hpp"
#include "starcal/json_io.hpp"

namespace starcal {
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

namespace {

const cv::Scalar kTruthColour{60, 60, 255}, kSpotColour{80, 220, 80}, kSaturatedColour{0, 140, 255};
const cv::Scalar kLabelColour{0, 230, 255}, kArrowColour{255, 200, 0};

void drawDistortion(cv::Mat& view, const CameraModel& c, double scale) {
  for (int gy = 1; gy < 8; ++gy) {
    for (int gx = 1; gx < 8; ++gx) {
      const Eigen::Vector2d ideal_px(gx * c.width_px / 8.0, gy * c.height_px / 8.0);
      const Eigen::Vector2d ideal_mm = principalMmFromPixel(c, ideal_px);
      const Eigen::Vector2d distorted_px = pixelFromPrincipalMm(c, distortedFromIdeal(c, ideal_mm));
      const Eigen::Vector2d tip = ideal_px + 10.0 * (distorted_px - ideal_px);
      cv::arrowedLine(view, at(ideal_px.x(), ideal_px.y(), scale), at(tip.x(), tip.y(), scale), kArrowColour, 1, cv::LINE_AA,
                      0, 0.15);
    }
  }
}

std::string starLabel(const StarMatch& match, const StarCatalog* catalog) {
  std::string label = toString(match.catalog_id);
  if (!catalog) return label;
  const int index = catalog->indexOf(match.catalog_id);
  if (index >= 0 && !catalog->stars()[index].name.empty()) label += " " + catalog->stars()[index].name;
  return label;
}

bool overlapsAny(const cv::Rect& box, const std::vector<cv::Rect>& others) {
  return std::any_of(others.begin(), others.end(), [&](const cv::Rect& other) { return (box & other).area() > 0; });
}

bool inside(const cv::Rect& box, cv::Size view) {
  return box.x >= 0 && box.y >= 0 && box.br().x <= view.width && box.br().y <= view.height;
}

// Where one label of `size` may go near `star` (text origin and box): beside it at one of the four
// corners, else further out in eight directions (a leader line then joins them); none when every
// place is taken.
std::optional<std::pair<cv::Point, cv::Rect>> placeOne(cv::Point2d star, cv::Size size, int baseline, cv::Size view,
                                                       const std::vector<cv::Rect>& taken, const std::vector<cv::Rect>& spots) {
  std::vector<cv::Point> offsets = {{6, -4}, {6, size.height + 6}, {-6 - size.width, -4}, {-6 - size.width, size.height + 6}};
  for (const int reach : {18, 30}) {
    for (int k = 0; k < 8; ++k) {
      const double angle = k * 3.14159265358979 / 4.0;
      const int dx = static_cast<int>(std::lround(reach * std::cos(angle))), dy = static_cast<int>(std::lround(reach * std::sin(angle)));
      // The box on the far side of the point `reach` away, so it never covers its own star.
      offsets.push_back({dx >= 0 ? dx : dx - size.width, dy >= 0 ? dy + size.height : dy});
    }
  }
  for (const bool avoid_spots : {true, false}) {
    for (const cv::Point& offset : offsets) {
      const cv::Point origin(static_cast<int>(star.x) + offset.x, static_cast<int>(star.y) + offset.y);
      const cv::Rect box(origin.x, origin.y - size.height, size.width, size.height + baseline);
      if (inside(box, view) && !overlapsAny(box, taken) && !(avoid_spots && overlapsAny(box, spots))) return std::pair{origin, box};
    }
  }
  return std::nullopt;
}

// The point of `box` nearest to `p`: where a leader line from the star meets its label.
cv::Point2d nearestPointOf(const cv::Rect& box, cv::Point2d p) {
  return {std::clamp(p.x, double(box.x), double(box.br().x - 1)), std::clamp(p.y, double(box.y), double(box.br().y - 1))};
}

// A thin line from the edge of the star's circle to its label, so that a label in a crowd names
// one star only.
void drawLeader(cv::Mat& view, cv::Point2d star, const cv::Rect& label, int radius) {
  const cv::Point2d end = nearestPointOf(label, star);
  const cv::Point2d along = end - star;
  const double length = std::hypot(along.x, along.y);
  if (length <= radius + 1.0) return;  // the label touches the circle
  cv::line(view, star + along * (radius / length), end, kLabelColour, 1, cv::LINE_AA);
}

struct LegendEntry {
  cv::Scalar colour;
  std::string text;
};

std::vector<LegendEntry> legendOf(const FrameOverlay& overlay) {
  std::vector<LegendEntry> entries;
  const bool solved = overlay.identification && overlay.identification->solved;
  if (overlay.spots) {
    entries.push_back({kSpotColour, solved ? "green circle: detected spot, not identified (orange: saturated)"
                                           : "circle: detected spot (orange: saturated)"});
  }
  if (solved) {
    entries.push_back({kLabelColour, "yellow circle: identified star; label (HR), joined by a line, where there is room"});
  }
  if (overlay.truth) entries.push_back({kTruthColour, "cross: truth position"});
  if (overlay.distortion_camera) entries.push_back({kArrowColour, "arrow: distortion x10"});
  return entries;
}

// Draws the legend in the top-left corner; returns the area it covers.
cv::Rect drawLegend(cv::Mat& view, const std::vector<LegendEntry>& entries, double text_scale) {
  int y = 6, width = 0;
  for (const auto& entry : entries) {
    int baseline = 0;
    const cv::Size size = cv::getTextSize(entry.text, cv::FONT_HERSHEY_SIMPLEX, text_scale, 1, &baseline);
    cv::rectangle(view, {4, y, size.width + 8, size.height + baseline + 4}, {0, 0, 0}, cv::FILLED);
    cv::putText(view, entry.text, {8, y + size.height + 2}, cv::FONT_HERSHEY_SIMPLEX, text_scale, entry.colour, 1, cv::LINE_AA);
    y += size.height + baseline + 6;
    width = std::max(width, size.width + 8);
  }
  return {0, 0, width + 8, y + 2};
}

}  // namespace

std::vector<PlacedLabel> placeLabels(const std::vector<LabelRequest>& labels, cv::Size view, double text_scale,
                                     const std::vector<cv::Rect>& keep_clear, const std::vector<cv::Rect>& spots) {
  std::vector<cv::Rect> taken = keep_clear;
  std::vector<PlacedLabel> placed;
  for (const auto& label : labels) {
    int baseline = 0;
    const cv::Size size = cv::getTextSize(label.text, cv::FONT_HERSHEY_SIMPLEX, text_scale, 1, &baseline);
    const auto where = placeOne(label.star, size, baseline, view, taken, spots);
    if (!where) {
      placed.push_back({label.text, {}, {}, false});
      continue;
    }
    taken.push_back(where->second);
    placed.push_back({label.text, where->first, where->second, true});
  }
  return placed;
}

std::string overlayLegend(const FrameOverlay& overlay) {
  std::string text;
  for (const auto& entry : legendOf(overlay)) text += (text.empty() ? "" : "; ") + entry.text;
  if (overlay.identification && !overlay.identification->solved) text += (text.empty() ? "" : "; ") + std::string("not identified");
  return text.empty() ? "the image only" : text + ".";
}

cv::Mat inspectionView(const Image& image, const FrameOverlay& overlay, double scale) {
  cv::Mat grey = stretched(image);
  if (scale != 1.0) cv::resize(grey, grey, cv::Size(), scale, scale, scale < 1.0 ? cv::INTER_AREA : cv::INTER_NEAREST);
  cv::Mat view;
  cv::cvtColor(grey, view, cv::COLOR_GRAY2BGR);
  const double text_scale = std::clamp(0.35 * std::max(scale, 0.6), 0.3, 0.6);
  if (overlay.distortion_camera) drawDistortion(view, *overlay.distortion_camera, scale);
  if (overlay.truth) {
    for (const auto& star : overlay.truth->stars) {
      if (!star.on_detector || star.mag > 7.5) continue;
      cv::drawMarker(view, at(star.x_px, star.y_px, scale), kTruthColour, cv::MARKER_CROSS, 7, 1, cv::LINE_AA);
    }
  }
  const int radius = std::max(4, static_cast<int>(7 * scale));
  const bool solved = overlay.identification && overlay.identification->solved;
  if (overlay.spots) {
    for (const auto& spot : overlay.spots->spots) {
      cv::circle(view, at(spot.x_px, spot.y_px, scale), radius, spot.saturated ? kSaturatedColour : kSpotColour, 1, cv::LINE_AA);
    }
  }
  if (solved) {  // identified stars stand out from the spots nothing matched
    for (const auto& match : overlay.identification->matches) {
      cv::circle(view, at(match.x_px, match.y_px, scale), radius, kLabelColour, 1, cv::LINE_AA);
    }
  }
  const cv::Rect legend = drawLegend(view, legendOf(overlay), text_scale);
  if (solved) {
    std::vector<cv::Rect> spot_boxes;
    for (const auto& spot : overlay.spots ? overlay.spots->spots : std::vector<Spot>{}) {
      const cv::Point2d p = at(spot.x_px, spot.y_px, scale);
      spot_boxes.push_back({static_cast<int>(p.x) - radius, static_cast<int>(p.y) - radius, 2 * radius + 1, 2 * radius + 1});
    }
    std::vector<LabelRequest> requests;
    for (const auto& match : overlay.identification->matches) {
      requests.push_back({starLabel(match, overlay.catalog), at(match.x_px, match.y_px, scale)});
    }
    const auto placed = placeLabels(requests, view.size(), text_scale, {legend}, spot_boxes);
    for (std::size_t k = 0; k < placed.size(); ++k) {
      if (!placed[k].shown) continue;
      drawLeader(view, requests[k].star, placed[k].box, radius);
      cv::putText(view, placed[k].text, placed[k].origin, cv::FONT_HERSHEY_SIMPLEX, text_scale, kLabelColour, 1, cv::LINE_AA);
    }
  }
  return view;
}

std::vector<unsigned char> encodePng(const cv::Mat& bgr) {
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  return encodePngRgb8(rgb.cols, rgb.rows, std::vector<std::uint8_t>(rgb.data, rgb.data + rgb.total() * 3));
}

void writeInspection(const std::string& path, const cv::Mat& bgr) {
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  std::vector<std::uint8_t> pixels(rgb.data, rgb.data + rgb.total() * 3);
  writeImageRgb8(path, rgb.cols, rgb.rows, pixels);
}

namespace {

// An explicit path must exist (its loader says so); a default sidecar is used only when present.
std::string sidecarFor(const std::string& given, const std::string& frame, const std::string& suffix) {
  if (!given.empty()) return given;
  const std::string guess = sidecarPath(parentDirectory(frame), frame, suffix);
  std::error_code error;
  return std::filesystem::exists(guess, error) ? guess : "";
}

void checkSameSize(const std::string& frame, const Image& image, int width, int height, const char* what) {
  if (width == image.width && height == image.height) return;
  throw InputError(frame + ": the " + std::string(what) + " file is for a " + std::to_string(width) + "x" + std::to_string(height) +
                   " image, this one is " + std::to_string(image.width) + "x" + std::to_string(image.height));
}

}  // namespace

Inspection inspectFrame(const InspectRequest& request) {
  const Image image = loadImage(request.frame).image;
  std::optional<SpotList> spots;
  std::optional<Identification> identification;
  std::optional<FrameTruth> truth;
  std::optional<StarCatalog> catalog;
  FrameOverlay overlay;
  if (const auto path = sidecarFor(request.spots, request.frame, ".spots.json"); !path.empty()) {
    spots = loadSpots(path);
    checkSameSize(request.frame, image, spots->width_px, spots->height_px, "spots");
    overlay.spots = &*spots;
  }
  if (const auto path = sidecarFor(request.id, request.frame, ".id.json"); !path.empty()) {
    identification = loadIdentification(path);
    checkSameSize(request.frame, image, identification->width_px, identification->height_px, "identification");
    // The catalog the frame was identified with ("auto": the one its star_catalog names).
    catalog = catalogFor(resolvedCatalogChoice(request.catalog, std::vector<Identification>{*identification}),
                         CameraModel{}, defaultPatternCacheDir());
    overlay.identification = &*identification;
    overlay.catalog = &*catalog;
  }
  if (const auto path = sidecarFor(request.truth, request.frame, ".truth.json"); !path.empty()) {
    truth = loadTruth(path);
    overlay.truth = &*truth;
  }
  if (request.distortion_arrows) {
    if (truth) overlay.distortion_camera = &truth->true_camera;
    else if (identification && identification->solved) overlay.distortion_camera = &identification->camera_estimate;
    else throw InputError("--distortion-arrows needs a truth sidecar or a solved identification");
  }
  return {inspectionView(image, overlay, request.scale), overlayLegend(overlay),
          overlay.spots || overlay.identification || overlay.truth};
}

}  // namespace starcal
