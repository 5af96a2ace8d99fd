// Rendering speed: one he2016 frame into memory, and writing it as PNG or TIFF on its own.
#include <benchmark/benchmark.h>

#include <filesystem>

#include "starcal/json_io.hpp"
#include "starcal/render.hpp"

namespace starcal {
namespace {

struct Fixture {
  Sensor sensor = loadSensor(assetPath("sensors/he2016.json"));
  StarCatalog catalog = StarCatalog::load(defaultCatalogPath());
};

const Fixture& fixture() {
  static const Fixture f;
  return f;
}

void BM_RenderFrameInMemory(benchmark::State& state) {
  const auto& f = fixture();
  std::mt19937_64 rng(1);
  std::vector<Attitude> attitudes;
  for (int i = 0; i < 64; ++i) attitudes.push_back(randomAttitude(rng));
  std::size_t i = 0, stars = 0;
  for (auto _ : state) {
    const RenderedFrame frame = renderFrame(f.sensor, f.catalog, attitudes[i % attitudes.size()], i);
    stars += frame.truth.stars.size();
    benchmark::DoNotOptimize(frame.adu.data());
    ++i;
  }
  state.counters["stars_per_frame"] = double(stars) / double(i);
}
BENCHMARK(BM_RenderFrameInMemory)->Unit(benchmark::kMillisecond);

// One frame written as a 16-bit PNG (libpng, Huffman only) or an uncompressed 16-bit TIFF (the
// image plugin, OpenImageIO), with the file's size.
void BM_WriteFrame(benchmark::State& state) {
  const auto& f = fixture();
  const RenderedFrame frame = renderFrame(f.sensor, f.catalog, {10, 35, 0}, 1);
  const std::string extension = state.range(0) == 0 ? ".png" : ".tif";
  const std::string path = (std::filesystem::temp_directory_path() / ("starcal_bench" + extension)).string();
  writeImage16(path, frame.width, frame.height, frame.adu);  // the plugin opened before timing
  for (auto _ : state) writeImage16(path, frame.width, frame.height, frame.adu);
  state.SetLabel(extension.substr(1));
  state.counters["bytes"] = static_cast<double>(std::filesystem::file_size(path));
  std::filesystem::remove(path);
}
BENCHMARK(BM_WriteFrame)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace starcal

BENCHMARK_MAIN();
