#pragma once
// What the commands that write folders tell the user when they finish: a run's (or a merge's)
// summary lines and its verdict, and the he2016 experiment written out. The CLI prints these;
// it words nothing itself.
#include <functional>
#include <mutex>
#include <string>
#include <vector>

#include "starcal/requests.hpp"
#include "starcal/run.hpp"

namespace starcal {

// Thread-safe. Prints a progress line every so often on stderr (or a bar on a terminal) unless
// quiet; finish() ends the bar's line.
class ProgressLine {
 public:
  ProgressLine(std::string label, int total, bool quiet);
  void step();
  void finish();

 private:
  std::string label_;
  int total_;
  int done_ = 0;
  bool quiet_;
  bool terminal_;
  int last_percent_ = -1;
  std::mutex mutex_;
};

// report.html and timings.json of a finished run (or merge), its clock stopped first so that
// the report, timings.json and the summary give the same times.
void writeRunOutputs(RunResult& result, const std::string& out);
// The run's summary: frames, identification, calibrations (the recommended one with its
// quality), the truth of rendered frames, where the report is, and the times.
std::string runSummaryText(const RunResult& result, const std::string& out);

// 0; kNoSolution (with why, and a hint on the focal tolerance for photographs) when no frame
// was identified; kBadInput when some frames could not be processed.
struct RunVerdict {
  int exit_code = 0;
  std::vector<std::string> messages;  // for stderr, without the "starcal: " prefix
};
RunVerdict verdictOf(const RunResult& result);

// `starcal experiment he2016`: table.md/.json (Variant A and B), paper.md/.json, the band curves
// and report.html into `out`; returns table.md, then paper.md after a blank line.
std::string runExperimentRequested(const ExperimentRequest& request,
                                   const std::function<void(const std::string&)>& progress = {});

}  // namespace starcal
