#pragma once
// report.html: one self-contained file (inline SVG plots, an embedded PNG, no scripts, no network).
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "starcal/calibrate.hpp"
#include "starcal/detect_eval.hpp"
#include "starcal/identify_eval.hpp"
#include "starcal/sensor.hpp"

namespace starcal::cli {

struct ReportInput {
  const Sensor* sensor = nullptr;
  bool has_truth = false;
  nlohmann::json summary;
  nlohmann::json timings;
  const DetectionEvaluation* detection = nullptr;     // only with truth
  const IdentifyEvaluation* identification = nullptr;  // only with truth
  std::vector<int> matches_per_frame;
  std::vector<double> identify_ms;
  nlohmann::json calibrations = nlohmann::json::array();
  std::vector<PairAngleError> residuals_before, residuals_after;  // nominal and joint camera
  const CameraModel* joint_camera = nullptr;
  std::vector<unsigned char> thumbnail_png;
  std::string thumbnail_caption;
};

std::string reportHtml(const ReportInput& input);

}  // namespace starcal::cli
