#pragma once
// The steps `run` and `merge` share (pipeline/src/run.cpp defines them, merge.cpp uses them):
// claiming the run folder, the files it will hold, reading a finished frame's sidecars back, and
// calibrating and summarising what the frames gave. Internal to the pipeline library.
#include <chrono>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "starcal/frames.hpp"
#include "starcal/run.hpp"
#include "starcal/run_folder.hpp"

namespace starcal::run_steps {

double processCpuSeconds();  // this process's CPU time so far
bool exists(const std::string& path);
// Reads a complete frame's sidecars from `dir`: false when one is missing or unreadable.
bool loadFrameOutputs(const std::string& dir, bool rendered, bool image_expected, FrameRecord& record);
// Every file a run (or a merge, without frames) may write in its folder: its manifest.
std::vector<std::string> plannedOutputs(const std::vector<FrameRecord>& frames, bool simulate);
// The run folder locked for this run (claimed, kept for --resume, or cleared for --force).
std::shared_ptr<RunFolder> claimRunFolder(const RunOptions& options, const nlohmann::json& identity,
                                          const std::vector<std::string>& planned_outputs);
// What summary.json records of the run itself.
void recordRunSettings(const RunOptions& options, RunSummary& summary);
// The calibrations, then summary.json (the last file a complete run writes).
void writeCalibrationsAndSummary(const RunSummary& summary, const std::string& out);
// The frames' outcomes summarised and calibrated, and every summary file written.
void calibrateAndSummarise(const RunOptions& options, const BatchOutcome& batch, RunResult& result);
// The frames not identified (or skipped), with their reasons and failure kinds, as summary.json holds them.
nlohmann::json notesJson(const std::vector<FrameNote>& notes, const char* text_key);

}  // namespace starcal::run_steps
