#pragma once
// What starcal writes for people to read: the run's report.html (one self-contained file: inline
// SVG plots, an embedded PNG, no scripts, no network) and the he2016 experiment's table.md,
// paper.md and report.html.
#include <string>
#include <vector>

#include "starcal/experiment.hpp"
#include "starcal/run.hpp"

namespace starcal {

std::string runReportHtml(const RunResult& run);
std::string he2016TableMarkdown(const std::vector<TableRow>& rows, const Sensor& sensor);
// The paper's own computation (per-frame fits at its pointing): paper.md, the incidence-angle
// curve as SVGs (the paper's model; the joint model), and the experiment's report.html: paper.md
// with the figures drawn in under the curve's heading.
std::string he2016PaperMarkdown(const PaperTable2Reproduction& reproduction, const Sensor& sensor);
std::string he2016BandCurveSvg(const PaperTable2Reproduction& reproduction);
std::string he2016JointBandCurveSvg(const PaperTable2Reproduction& reproduction);
std::string he2016ExperimentHtml(const std::string& paper_markdown, const std::string& band_curve_figures);

}  // namespace starcal
