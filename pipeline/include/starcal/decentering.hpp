#pragma once
// The paper's experiment one step on: `starcal experiment decentering`. The he2016 camera with its
// radial distortion plus the decentering of a real lens (p1, p2), rendered, detected, identified
// and calibrated with the paper's model, the radial joint model, Brown-Conrady, and the model the
// data choose: how far an unmodelled decentering moves the focal length and the principal point.
#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "starcal/catalog.hpp"
#include "starcal/experiment.hpp"
#include "starcal/sensor.hpp"

namespace starcal {

// The decentering given to the true camera, in OpenCV's units: about 0.2 px at the corners of the
// he2016 detector.
inline constexpr double kDecenteringP1 = 5e-4, kDecenteringP2 = -3e-4;

// The sensor with its true camera made Brown-Conrady: its radial terms as k1 = q1 f^2 (k2, k3 the
// same way) and the decentering above.
Sensor decentredSensor(const Sensor& sensor);

// One fit's errors against the truth, over the seeds (micrometres; p1, p2 as they are).
struct DecenteringRow {
  std::string fit;         // "paper (f, cx, cy)", "radial", "brown_conrady", "chosen by the data"
  int determined_seeds = 0;
  std::string reason;      // why a seed was not determined (the first)
  OverSeeds f_error_um, cx_error_um, cy_error_um, p1, p2, rms_after_arcsec;
  double f_standard_error_um = 0.0;  // mean over the seeds
  int brown_conrady_chosen = 0;      // seeds in which the fit is Brown-Conrady
};

std::vector<DecenteringRow> runDecenteringExperiment(const Sensor& sensor, const StarCatalog& catalog, int frames, int seeds,
                                                     std::uint64_t first_seed,
                                                     const std::function<void(const std::string&)>& progress = {});
nlohmann::json toJson(const std::vector<DecenteringRow>& rows, const Sensor& decentred);
std::string decenteringTableMarkdown(const std::vector<DecenteringRow>& rows, const Sensor& decentred, int frames);

}  // namespace starcal
