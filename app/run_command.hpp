#pragma once
// `starcal run`: its flags, the pipeline library's run, the report, and the console summary.
#include <CLI/CLI.hpp>
#include <string>
#include <vector>

#include "cli_common.hpp"
#include "starcal/deep_catalog.hpp"
#include "starcal/run.hpp"

namespace starcal::cli {

struct RunCommand {
  RunOptions options;
  CameraChoice camera;
  double focal_tolerance_percent = 100.0 * kDefaultFocalTolerance;
  std::string pointing, save_frames, shard, sky_model = toString(options.sky.sky_model);
  SkyFlags sky;
  RenderedFlags rendered;
  bool quiet = false;
  CLI::App* app = nullptr;
  FieldSearches searches;  // one search of the range for every camera of the folder

  void add(CLI::App& parent);
  // 0; 3 when some frames could not be processed; 4 when none was identified; 5 (an OutputError,
  // told by runSelected) when the disk is full or read-only; 130 when interrupted.
  int run();

 private:
  // One run of one camera: rendered (no images), or of the images given (one size).
  int runOne(RunOptions& options, const std::vector<std::string>& images);
};

// `starcal merge`: shards of one run combined as if one run had made them.
struct MergeCommand {
  MergeRequest request;
  bool refit = false, combine = false;
  CLI::App* app = nullptr;

  void add(CLI::App& parent);
  int run();
};

}  // namespace starcal::cli
