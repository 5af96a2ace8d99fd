#include "star_selection.hpp"

#include <cmath>
#include <string>
#include <utility>

#include "pair_model.hpp"
#include "starcal/attitude.hpp"
#include "starcal/error.hpp"
#include "starcal/sky.hpp"

namespace starcal {
namespace calib {
namespace {

bool selected(StarSelection selection, double alpha, double beta, double gamma) {
  switch (selection) {
    case StarSelection::kCase1: return alpha < beta;
    case StarSelection::kCase2: return std::abs(alpha - beta) <= gamma;
    case StarSelection::kCase3: return alpha > beta;
    case StarSelection::kAll: return true;
  }
  return false;
}

}  // namespace

// The stars a selection keeps (incidence angle measured with the nominal camera, as the paper
// does); frames left with fewer than two stars are dropped.
std::vector<CalibrationFrame> selectStars(const std::vector<CalibrationFrame>& input_frames, const CameraModel& nominal,
                                          const CalibrationOptions& options, double beta) {
  const double gamma = options.gamma_deg * kDegToRad;
  std::vector<CalibrationFrame> frames;
  for (const auto& frame : input_frames) {
    CalibrationFrame kept{frame.name, {}, frame.residual_rms_px, frame.identified_focal_scale, frame.parity, frame.sky};
    for (const auto& star : frame.stars) {
      if (selected(options.selection, incidenceAngleRad(nominal, star), beta, gamma)) kept.stars.push_back(star);
    }
    if (kept.stars.size() >= 2) frames.push_back(std::move(kept));
  }
  return frames;
}

}  // namespace calib

std::string skyOfFrames(const std::vector<CalibrationFrame>& frames, SkyModel sky_model) {
  int observed = 0;
  const CalibrationFrame* first = nullptr;
  for (const auto& frame : frames) {
    if (!frame.sky) continue;
    ++observed;
    if (!first) first = &frame;
  }
  if (sky_model == SkyModel::kCatalog) {
    return std::string("catalog places, as asked (sky model catalog): refraction and aberration are in the angles, "
                       "and the focal length includes the atmosphere's scale");
  }
  if (observed == 0) return kUncorrectedSkyNote;
  const std::string count = std::to_string(observed) + (observed == static_cast<int>(frames.size()) ? "" : " of " + std::to_string(frames.size()));
  std::string text = "observed sky (" + count + " frames): " + skyCorrectionsText(first->sky);
  if (observed < static_cast<int>(frames.size())) {
    text += "; the other frames have no time or place: their angles include the atmosphere's";
  }
  return text;
}

double incidenceAngleRad(const CameraModel& nominal, const CalibrationStar& star) {
  return angleFromBoresightRad(nominal, calib::distortedMm(nominal, star));  // the measured (distorted) point, as the paper selects
}

bool selectionKeeps(const CalibrationOptions& options, const CameraModel& nominal, const CalibrationStar& star) {
  const double beta = betaMaxRad(options.q1_for_beta, nominal.focal_mm, options.epsilon_mm);
  return calib::selected(options.selection, incidenceAngleRad(nominal, star), beta, options.gamma_deg * kDegToRad);
}

double betaMaxRad(double q1, double focal_mm, double epsilon_mm) {
  return std::atan(std::sqrt(epsilon_mm / (q1 * focal_mm * focal_mm * focal_mm)));
}

std::vector<CalibrationFrame> calibrationFrames(const std::vector<Identification>& identifications,
                                                const StarCatalog& catalog, SkyModel sky_model) {
  std::vector<CalibrationFrame> frames;
  for (const auto& id : identifications) {
    if (!id.solved) continue;
    CalibrationFrame frame;
    if (sky_model == SkyModel::kObserved) frame.sky = id.sky;
    const std::optional<ObservedSky> sky = frame.sky ? std::optional<ObservedSky>(*frame.sky) : std::nullopt;
    frame.name = id.image.empty() ? id.spots_file : id.image;
    frame.residual_rms_px = id.residual_rms_px;
    frame.identified_focal_scale = id.focal_scale;
    frame.parity = id.camera_estimate.parity;
    for (const auto& match : id.matches) {
      const int index = catalog.indexOf(match.catalog_id);
      if (index < 0) {
        throw InputError(frame.name + ": " + toString(match.catalog_id) + " is not in the catalog (" + catalog.description() + ")");
      }
      // Where the star was when the frame was taken: the epoch its identification used.
      const Eigen::Vector3d place = catalog.unitAtEpoch(index, id.epoch_year);
      frame.stars.push_back({match.catalog_id, match.x_px, match.y_px, sky ? sky->observedDirection(place) : place});
    }
    frames.push_back(std::move(frame));
  }
  return frames;
}

}  // namespace starcal
