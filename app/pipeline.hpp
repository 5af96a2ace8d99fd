#pragma once
// Batch work over many frames, shared by the subcommands and `starcal run`.
#include <string>
#include <vector>

#include "cli_common.hpp"
#include "starcal/catalog.hpp"
#include "starcal/render.hpp"
#include "starcal/sensor.hpp"

namespace starcal::cli {

struct RenderJob {
  std::vector<Attitude> attitudes;
  std::uint64_t base_seed = 1;
  std::string out_dir;
  std::string extension = ".png";
  RenderOptions options;
  int threads = 2;
  bool quiet = false;
};

struct RenderedFile {
  std::string image_path;
  std::string truth_path;
};

// Renders every attitude (frame i with frameSeed(base_seed, i)) to out_dir/frame_NNNN.ext plus
// its truth sidecar frame_NNNN.truth.json.
std::vector<RenderedFile> renderToDirectory(const Sensor& sensor, const std::string& sensor_path,
                                            const StarCatalog& catalog, const RenderJob& job);
std::string frameStem(int index);

}  // namespace starcal::cli
