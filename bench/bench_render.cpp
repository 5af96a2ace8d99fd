// Rendering speed: one he2016 frame into memory, and the 16-bit PNG write on its own.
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

void BM_WritePng16(benchmark::State& state) {
  const auto& f = fixture();
  const RenderedFrame frame = renderFrame(f.sensor, f.catalog, {10, 35, 0}, 1);
  const std::string path = (std::filesystem::temp_directory_path() / "starcal_bench.png").string();
  for (auto _ : state) writeImage16(path, frame.width, frame.height, frame.adu);
  std::filesystem::remove(path);
}
BENCHMARK(BM_WritePng16)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace starcal

BENCHMARK_MAIN();
