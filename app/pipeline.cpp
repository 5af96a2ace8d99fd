#include "pipeline.hpp"

#include <cstdio>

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

}  // namespace starcal::cli
