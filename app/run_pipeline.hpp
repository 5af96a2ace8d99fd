#pragma once
// `starcal run`: render (or load) -> detect -> identify -> calibrate into one folder, with a
// summary, a report, per-frame failure handling, interruption and --resume.
#include <optional>
#include <string>

#include "cli_common.hpp"
#include "starcal/attitude.hpp"
#include "starcal/catalog.hpp"

namespace starcal::cli {

struct RunOptions {
  CameraFlags camera;  // --sensor / --fov-deg / --focal-mm + --pitch-mm
  std::string default_sensor = assetPath("sensors/he2016.json");  // rendering without --sensor
  std::string catalog = defaultCatalogPath();
  int frames = 100;
  std::uint64_t seed = 1;
  std::optional<Attitude> pointing;  // fixed pointing; random attitudes otherwise
  std::string method = "gauss";
  std::string out = "starcal-out";
  std::string from_images;  // detect -> identify -> calibrate on these images instead of rendering
  double focal_tolerance = 0.15;  // --from-images: how far the nominal focal length may be off
  bool resume = false;
  bool force = false;  // empty a non-empty --out that holds another run (or none) first
  bool quiet = false;
};

// Returns the exit code (0; 3 when some frames could not be processed; 130 when interrupted).
int runPipeline(const RunOptions& options);

}  // namespace starcal::cli
