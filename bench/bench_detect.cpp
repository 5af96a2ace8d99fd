// Detection speed: one he2016 frame (16-bit values, held in memory as float) to centroided spots.
#include <benchmark/benchmark.h>

#include "starcal/detect.hpp"
#include "starcal/json_io.hpp"
#include "starcal/render.hpp"

namespace starcal {
namespace {

struct Frames {
  std::vector<Image> images;
  std::vector<RenderedFrame> raw;
  DetectOptions options;
  Frames() {
    const Sensor sensor = loadSensor(assetPath("sensors/he2016.json"));
    const StarCatalog catalog = StarCatalog::load(defaultCatalogPath());
    std::mt19937_64 rng(1);
    for (int i = 0; i < 16; ++i) {
      raw.push_back(renderFrame(sensor, catalog, randomAttitude(rng), i));
      images.push_back(imageFromFrame(raw.back()));
    }
    options = detectOptionsFor(sensor);
  }
};

const Frames& frames() {
  static const Frames f;
  return f;
}

void BM_DetectFrame(benchmark::State& state) {
  const auto& f = frames();
  DetectOptions options = f.options;
  options.method = static_cast<CentroidMethod>(state.range(0));
  std::size_t i = 0, spots = 0;
  for (auto _ : state) {
    const SpotList list = detectSpots(f.images[i % f.images.size()], options);
    spots += list.spots.size();
    ++i;
  }
  state.SetLabel(toString(options.method));
  state.counters["spots_per_frame"] = double(spots) / double(i);
}
BENCHMARK(BM_DetectFrame)->Arg(0)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);

void BM_BackgroundOnly(benchmark::State& state) {
  const auto& f = frames();
  for (auto _ : state) benchmark::DoNotOptimize(estimateBackground(f.images[0], 64));
}
BENCHMARK(BM_BackgroundOnly)->Unit(benchmark::kMillisecond);

// Turning the 16-bit ADC counts into the float frame detection works on (part of decoding).
void BM_U16ToFloat(benchmark::State& state) {
  const auto& f = frames();
  for (auto _ : state) benchmark::DoNotOptimize(imageFromFrame(f.raw[0]));
}
BENCHMARK(BM_U16ToFloat)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace starcal

BENCHMARK_MAIN();
