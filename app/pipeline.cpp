#include "pipeline.hpp"

#include <cmath>
#include <cstdio>

#include "starcal/error.hpp"

#include "starcal/files.hpp"
#include "starcal/image_io.hpp"
#include "starcal/json_io.hpp"
#include "starcal/parallel.hpp"

namespace starcal::cli {

std::string frameStem(int index) {
  char name[32];
  std::snprintf(name, sizeof name, "frame_%04d", index);
  return name;
}

std::vector<RenderedFile> renderToDirectory(const Sensor& sensor, const std::string& sensor_path,
                                            const StarCatalog& catalog, const RenderJob& job) {
  ensureDirectory(job.out_dir);
  const int count = static_cast<int>(job.attitudes.size());
  std::vector<RenderedFile> files(count);
  Progress progress("render", count, job.quiet);
  parallelFor(count, job.threads, [&](int i) {
    RenderedFrame frame = renderFrame(sensor, catalog, job.attitudes[i], frameSeed(job.base_seed, i), job.options);
    const std::string stem = frameStem(i);
    files[i].image_path = joinPath(job.out_dir, stem + job.extension);
    files[i].truth_path = joinPath(job.out_dir, stem + ".truth.json");
    frame.truth.image = stem + job.extension;
    frame.truth.sensor = sensor_path;
    writeImage16(files[i].image_path, frame.width, frame.height, frame.adu);
    writeJsonFile(files[i].truth_path, toJson(frame.truth));
    progress.step();
  });
  progress.finish();
  return files;
}

LoadedImage loadFrameFor(const std::string& path, const Sensor* sensor, double* saturation_adu) {
  LoadedImage loaded = loadImage(path);
  if (sensor && (loaded.image.width != sensor->nominal.width_px || loaded.image.height != sensor->nominal.height_px)) {
    throw InputError(path + ": image is " + std::to_string(loaded.image.width) + "x" +
                     std::to_string(loaded.image.height) + " but the sensor is " +
                     std::to_string(sensor->nominal.width_px) + "x" + std::to_string(sensor->nominal.height_px));
  }
  // A camera described by its geometry alone clips where its data say, not where a default
  // detector would.
  if (saturation_adu && (!sensor || !sensor->has_detector)) *saturation_adu = saturationLevelOf(loaded);
  return loaded;
}

void checkSpotsBelongToSensor(const SpotList& spots, const Sensor& sensor, const std::string& file) {
  if (spots.width_px != sensor.nominal.width_px || spots.height_px != sensor.nominal.height_px) {
    throw InputError(file + ": spots come from a " + std::to_string(spots.width_px) + "x" +
                     std::to_string(spots.height_px) + " image but the sensor is " +
                     std::to_string(sensor.nominal.width_px) + "x" + std::to_string(sensor.nominal.height_px));
  }
}

std::string sidecarPath(const std::string& out_dir, const std::string& image_path, const std::string& suffix) {
  return joinPath(out_dir, fileName(stripExtension(image_path)) + suffix);
}

}  // namespace starcal::cli
