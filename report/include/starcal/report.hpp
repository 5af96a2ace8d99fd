#pragma once
// What starcal writes for people to read: the run's report.html (one self-contained file: inline
// SVG plots, an embedded PNG, no scripts, no network) and the he2016 experiment's table.md.
#include <string>
#include <vector>

#include "starcal/experiment.hpp"
#include "starcal/run.hpp"

namespace starcal {

std::string runReportHtml(const RunResult& run);
std::string he2016TableMarkdown(const std::vector<TableRow>& rows, const Sensor& sensor);

}  // namespace starcal
