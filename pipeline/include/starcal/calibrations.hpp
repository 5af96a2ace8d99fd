#pragma once
// The set of calibrations a run reports, shared by `starcal run` and `starcal experiment`: the
// joint model (the recommended one: it fits what the data determine), then the paper's model on
// its three beta_max selections and on all stars, to compare with its Table 2.
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "starcal/calibrate.hpp"

namespace starcal {

struct CalibrationFit {
  CalibrationModel model;
  StarSelection selection;
};
inline constexpr CalibrationFit kTable2Fits[] = {{CalibrationModel::kJoint, StarSelection::kAll},
                                                 {CalibrationModel::kPaper, StarSelection::kCase1},
                                                 {CalibrationModel::kPaper, StarSelection::kCase2},
                                                 {CalibrationModel::kPaper, StarSelection::kCase3},
                                                 {CalibrationModel::kPaper, StarSelection::kAll}};

struct CalibrationOutcome {
  CalibrationFit fit;
  std::optional<CalibrationResult> result;  // empty when the data do not determine it
  std::string reason;                       // why not
  bool recommended() const { return fit.model == CalibrationModel::kJoint; }
  std::string name() const;  // "calibration_joint_all": its files' stem
};

// Every fit of kTable2Fits on the same frames; the joint one through
// calibrateWhatTheDataDetermine, in the model `lens` names (empty: the data's choice); each
// result says which places (`sky_model`) its frames were built from.
std::vector<CalibrationOutcome> calibrateTable2Fits(const std::vector<CalibrationFrame>& frames, const CameraModel& nominal,
                                                    std::optional<DistortionModel> lens = std::nullopt,
                                                    SkyModel sky_model = SkyModel::kObserved);

// The outcome's JSON (its result's, with "recommended"; "determined": false and the reason when
// not determined), with "error_vs_truth" when the true camera is known.
nlohmann::json toJson(const CalibrationOutcome& outcome, const CameraModel* truth);

}  // namespace starcal
