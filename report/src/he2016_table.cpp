#include <cstdio>

#include "starcal/attitude.hpp"
#include "starcal/report.hpp"

namespace starcal {

std::string he2016TableMarkdown(const std::vector<TableRow>& rows, const Sensor& sensor) {
  std::string md;
  char line[1024];
  std::snprintf(line, sizeof line,
                "# He et al. 2016, Table 2, reproduced through render -> detect -> identify -> calibrate\n\n"
                "True df = %.4f mm (nominal f %.2f mm, true f %.2f mm), true principal point (%.3f, %.3f) mm, "
                "true q1 = %.2e mm^-2. beta_max = %.3f deg (eq. 15, epsilon 0.05 mm).\n"
                "Errors are estimate minus truth; values are means over the seeds, spread is the standard deviation "
                "of the error over seeds; standard errors account for pairs sharing stars (see below).\n\n",
                sensor.truth.focal_mm - sensor.nominal.focal_mm, sensor.nominal.focal_mm, sensor.truth.focal_mm,
                sensor.truth.cx_mm, sensor.truth.cy_mm, sensor.truth.q1,
                betaMaxRad(5e-4, sensor.nominal.focal_mm, 0.05) * kRadToDeg);
  md += line;
  md += "| variant | selection | model | seeds | frames | pairs | est. df (mm) | error (mm) | std. error (mm) | spread (mm) | "
        "cx, cy error (µm) | q1 | rms after (\") | rms, true camera (\") | paper df / accuracy (mm) |\n";
  md += "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& r : rows) {
    const std::string paper = r.paper_df_mm > 0 ? std::to_string(r.paper_df_mm).substr(0, 6) + " / " +
                                                      std::to_string(r.paper_accuracy_mm).substr(0, 6)
                                                : "-";
    if (!r.determined) {
      std::snprintf(line, sizeof line, "| %s | %s | %s | - | - | - | not determined | - | - | - | - | - | - | - | %s |\n",
                    r.variant.c_str(), r.selection.c_str(), r.model.c_str(), paper.c_str());
      md += line;
      md += "|  | | | | | | *" + r.reason + "* | | | | | | | | |\n";
      continue;
    }
    std::snprintf(line, sizeof line,
                  "| %s | %s | %s | %d | %d | %d | %.4f | %+.5f | %.5f | %.5f | %+.2f, %+.2f | %s | %.2f | %s | %s |\n",
                  r.variant.c_str(), r.selection.c_str(), r.model.c_str(), r.seeds, r.frames, r.pairs, r.df_mm,
                  r.error_mm, r.standard_error_mm, r.spread_mm, r.cx_error_mm * 1e3, r.cy_error_mm * 1e3,
                  r.model == "joint" ? (std::to_string(r.q1 * 1e4).substr(0, 6) + "e-4").c_str() : "(0)",
                  r.rms_after_arcsec,
                  r.rms_true_camera_arcsec > 0 ? std::to_string(r.rms_true_camera_arcsec).substr(0, 5).c_str() : "-",
                  paper.c_str());
    md += line;
  }
  md += "\nStandard errors against the spread over seeds (spread / mean standard error; near 1 when the standard "
        "errors are right):\n\n| variant | selection | model | parameter | mean std. error | spread | ratio |\n"
        "|---|---|---|---|---|---|---|\n";
  for (const auto& r : rows) {
    for (const auto& p : r.parameters) {
      std::snprintf(line, sizeof line, "| %s | %s | %s | %s | %.4g | %.4g | %.2f |\n", r.variant.c_str(), r.selection.c_str(),
                    r.model.c_str(), p.name.c_str(), p.mean_standard_error, p.spread,
                    p.ratio());
      md += line;
    }
  }
  return md;
}

}  // namespace starcal
