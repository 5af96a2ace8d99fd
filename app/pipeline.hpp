#pragma once
// Batch work over many frames, shared by the subcommands and `starcal run`.
#include <string>
#include <vector>

#include "cli_common.hpp"
#include "starcal/catalog.hpp"
#include "starcal/detect.hpp"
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

// Loads an image for `sensor` (when given), refusing a size that does not belong to it.
LoadedImage loadFrameFor(const std::string& path, const Sensor* sensor, double* saturation_adu);
// Refuses spots measured on an image of another size than the sensor's detector.
void checkSpotsBelongToSensor(const SpotList& spots, const Sensor& sensor, const std::string& file);
// <dir>/<image stem><suffix>, e.g. spots file of frame_0001.png.
std::string sidecarPath(const std::string& out_dir, const std::string& image_path, const std::string& suffix);

}  // namespace starcal::cli
