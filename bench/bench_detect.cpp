// Detection speed: one he2016 frame held in memory (16-bit counts, or the same as float) to
// centroided spots. The frames cycle through 16 renders so that no run sees a warm cache.
#include <benchmark/benchmark.h>

#include <filesystem>

#include "starcal/detect.hpp"
#include "starcal/json_io.hpp"
#include "starcal/render.hpp"

namespace starcal {
namespace {

struct Frames {
  std::vector<Image> images;
  std::vector<Image16> counts;
  std::vector<RenderedFrame> raw;
  DetectOptions options;
  Frames() {
    const Sensor sensor = loadSensor(assetPath("sensors/he2016.json"));
    const StarCatalog catalog = StarCatalog::load(defaultCatalogPath());
    std::mt19937_64 rng(1);
    for (int i = 0; i < 16; ++i) {
      raw.push_back(renderFrame(sensor, catalog, randomAttitude(rng), i));
      images.push_back(imageFromFrame(raw.back()));
      counts.push_back({raw.back().width, raw.back().height, raw.back().adu});
    }
    options = detectOptionsFor(sensor);
  }
};

const Frames& frames() {
  static const Frames f;
  return f;
}

template <class Pixel>
void detectCycling(benchmark::State& state, const std::vector<PixelImage<Pixel>>& images) {
  DetectOptions options = frames().options;
  options.method = static_cast<CentroidMethod>(state.range(0));
  std::size_t i = 0, spots = 0;
  for (auto _ : state) {
    const SpotList list = detectSpots(images[i % images.size()], options);
    spots += list.spots.size();
    ++i;
  }
  state.SetLabel(toString(options.method));
  state.counters["spots_per_frame"] = double(spots) / double(i);
}

// The measure: a 16-bit frame in memory, as rendered or as read from a 16-bit file.
void BM_DetectFrame(benchmark::State& state) { detectCycling(state, frames().counts); }
BENCHMARK(BM_DetectFrame)->Arg(0)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);

// Float frames (FITS, or anything not a grey integer file) take the float path.
void BM_DetectFloatFrame(benchmark::State& state) { detectCycling(state, frames().images); }
BENCHMARK(BM_DetectFloatFrame)->Arg(2)->Unit(benchmark::kMillisecond);

void BM_BackgroundOnly(benchmark::State& state) {
  const auto& f = frames();
  std::size_t i = 0;
  for (auto _ : state) benchmark::DoNotOptimize(estimateBackground(f.counts[i++ % f.counts.size()], 64));
}
BENCHMARK(BM_BackgroundOnly)->Unit(benchmark::kMillisecond);

// Background plus the full-frame scan, with a threshold no pixel reaches: the cost of looking
// at every pixel once, before any spot is grown or centroided.
void BM_BackgroundAndScan(benchmark::State& state) {
  DetectOptions options = frames().options;
  options.threshold_sigma = 1e6;
  std::size_t i = 0;
  for (auto _ : state) benchmark::DoNotOptimize(detectSpots(frames().counts[i++ % frames().counts.size()], options));
}
BENCHMARK(BM_BackgroundAndScan)->Unit(benchmark::kMillisecond);

// What the float path costs first: the counts turned into a float frame.
void BM_U16ToFloat(benchmark::State& state) {
  const auto& f = frames();
  for (auto _ : state) benchmark::DoNotOptimize(imageFromFrame(f.raw[0]));
}
BENCHMARK(BM_U16ToFloat)->Unit(benchmark::kMillisecond);

// File decode, measured apart from detection: one frame as a 16-bit PNG and as a 16-bit TIFF,
// read back into counts and float (PNG by libpng, TIFF by OpenImageIO in the image plugin).
void BM_DecodeFrameFile(benchmark::State& state) {
  const auto& f = frames();
  const std::string path = (std::filesystem::temp_directory_path() /
                            ("starcal_bench_decode" + std::string(state.range(0) == 0 ? ".png" : ".tif")))
                               .string();
  writeImage16(path, f.raw[0].width, f.raw[0].height, f.raw[0].adu);
  for (auto _ : state) benchmark::DoNotOptimize(loadImage(path));
  state.SetLabel(state.range(0) == 0 ? "png" : "tiff");
  std::filesystem::remove(path);
}
BENCHMARK(BM_DecodeFrameFile)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace starcal

BENCHMARK_MAIN();
