#pragma once
// He et al. 2016, Table 2, reproduced through render -> detect -> identify -> calibrate:
// `starcal experiment he2016`. Variant A: the paper's fixed pointing; variant B: random
// attitudes, repeated over seeds.
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "starcal/calibrations.hpp"
#include "starcal/catalog.hpp"
#include "starcal/sensor.hpp"

namespace starcal {

// The paper's Table 2 (df and accuracy in mm) for its three selections.
struct PaperTable2Row {
  StarSelection selection;
  double df_mm, accuracy_mm;
};
inline constexpr PaperTable2Row kPaperTable2[] = {{StarSelection::kCase1, 0.8816, 0.0116},
                                                  {StarSelection::kCase2, 0.9261, 0.0561},
                                                  {StarSelection::kCase3, 0.9924, 0.1224}};

struct TableRow {
  std::string variant, selection, model;
  int seeds = 0, frames = 0, pairs = 0;
  bool determined = false;
  std::string reason;  // when not determined
  double df_mm = 0, error_mm = 0, standard_error_mm = 0, spread_mm = 0;  // means over seeds
  double q1 = 0, cx_error_mm = 0, cy_error_mm = 0, rms_after_arcsec = 0;
  double rms_true_camera_arcsec = 0;  // the centroid-noise floor on the same stars
  double paper_df_mm = -1, paper_accuracy_mm = -1;
  // Each free parameter's spread over the seeds against its mean reported standard error: a
  // ratio near 1 means the standard errors are right.
  struct ParameterCheck {
    std::string name;
    double mean_standard_error = 0, spread = 0;
    double ratio() const { return mean_standard_error > 0 ? spread / mean_standard_error : 0.0; }
  };
  std::vector<ParameterCheck> parameters;
};

// `progress` hears one line per simulated run ("B: random attitudes, seed 3 (2 of 5)").
std::vector<TableRow> runHe2016Experiment(const Sensor& sensor, const StarCatalog& catalog, int frames, int seeds,
                                          std::uint64_t first_seed,
                                          const std::function<void(const std::string&)>& progress = {});
nlohmann::json toJson(const std::vector<TableRow>& rows);

}  // namespace starcal
