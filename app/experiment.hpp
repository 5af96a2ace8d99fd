#pragma once
// In-memory render -> detect -> identify for many frames, and the paper's Table 2 experiment.
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "starcal/calibrate.hpp"
#include "starcal/catalog.hpp"
#include "starcal/detect.hpp"
#include "starcal/identify.hpp"
#include "starcal/sensor.hpp"

namespace starcal::cli {

// The fits of the Table 2 reproduction, shared by `starcal run` and `starcal experiment`: the
// joint model first, then the paper's model on its three selections and on all stars.
struct CalibrationFit {
  CalibrationModel model;
  StarSelection selection;
};
inline constexpr CalibrationFit kTable2Fits[] = {{CalibrationModel::kJoint, StarSelection::kAll},
                                                 {CalibrationModel::kPaper, StarSelection::kCase1},
                                                 {CalibrationModel::kPaper, StarSelection::kCase2},
                                                 {CalibrationModel::kPaper, StarSelection::kCase3},
                                                 {CalibrationModel::kPaper, StarSelection::kAll}};

struct SimulatedFrame {
  FrameTruth truth;
  SpotList spots;
  Identification identification;
};

std::vector<SimulatedFrame> simulateFrames(const Sensor& sensor, const StarCatalog& catalog,
                                           const FieldDatabases& databases, const std::vector<Attitude>& attitudes,
                                           std::uint64_t seed, CentroidMethod method);

struct TableRow {
  std::string variant, selection, model;
  int seeds = 0, frames = 0, pairs = 0;
  bool determined = false;
  std::string reason;                   // when not determined
  double df_mm = 0, error_mm = 0, standard_error_mm = 0, spread_mm = 0;  // means over seeds
  double q1 = 0, cx_error_mm = 0, cy_error_mm = 0, rms_after_arcsec = 0;
  double rms_true_camera_arcsec = 0;  // the centroid-noise floor on the same stars
  double paper_df_mm = -1, paper_accuracy_mm = -1;
  // Each free parameter's spread over the seeds against its mean reported standard error: a
  // ratio near 1 means the standard errors are right.
  struct ParameterCheck {
    std::string name;
    double mean_standard_error = 0, spread = 0;
  };
  std::vector<ParameterCheck> parameters;
};

// Runs Variant A (fixed pointing) and Variant B (random attitudes, `seeds` repetitions).
// `progress` hears one line per simulated run ("B: random attitudes, seed 3 (2 of 5)").
std::vector<TableRow> runHe2016Experiment(const Sensor& sensor, const StarCatalog& catalog, int frames, int seeds,
                                          std::uint64_t first_seed,
                                          const std::function<void(const std::string&)>& progress = {});
std::string tableMarkdown(const std::vector<TableRow>& rows, const Sensor& sensor);
nlohmann::json tableJson(const std::vector<TableRow>& rows);

}  // namespace starcal::cli
