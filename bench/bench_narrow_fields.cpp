// Narrow fields: the deep catalog loaded from its cache, a 4 deg and a 2 deg field's
// pattern database built and loaded, and identification of rendered 4 deg frames. A control
// (the bundled catalog's 20 deg identification) runs in the same process for comparison.
#include <benchmark/benchmark.h>

#include <filesystem>
#include <random>
#include <unistd.h>

#include "starcal/deep_catalog.hpp"
#include "starcal/detect.hpp"
#include "starcal/identify.hpp"
#include "starcal/json_io.hpp"
#include "starcal/render.hpp"

namespace starcal {
namespace {

// This process's cache folder, removed when it ends (a function's static: it outlives every use).
struct BenchCache {
  std::string dir = (std::filesystem::temp_directory_path() / ("starcal-bench-narrow-" + std::to_string(::getpid()))).string();
  ~BenchCache() {
    std::error_code ignored;
    std::filesystem::remove_all(dir, ignored);
  }
};

std::string benchCache() {
  static const BenchCache cache;
  return cache.dir;
}

const StarCatalog& deep() {
  static const StarCatalog catalog = loadDeepCatalog(benchCache());
  return catalog;
}

struct NarrowWorld {
  Sensor sensor = loadSensor(assetPath("sensors/narrow4.json"));
  PatternDatabase database = PatternDatabase::build(deep(), patternOptionsFor(sensor.nominal, deep()));
  IdentifyOptions options = identifyOptionsFor(sensor.nominal, deep(), 0.10);
  std::vector<SpotList> spots;
  NarrowWorld() {
    const DetectOptions detect = detectOptionsFor(sensor);
    std::mt19937_64 rng(1);
    for (int i = 0; i < 50; ++i) {
      spots.push_back(detectSpots(imageFromFrame(renderFrame(sensor, deep(), randomAttitude(rng), i)), detect));
    }
  }
};

const NarrowWorld& narrow() {
  static const NarrowWorld w;
  return w;
}

void BM_LoadDeepCatalogFromCache(benchmark::State& state) {
  deep();  // the cache file written once
  std::size_t stars = 0;
  for (auto _ : state) stars = loadDeepCatalog(benchCache()).stars().size();
  state.counters["stars"] = static_cast<double>(stars);
}
BENCHMARK(BM_LoadDeepCatalogFromCache)->Unit(benchmark::kMillisecond);

// Arg: the sensor, 4 or 2 deg.
void BM_BuildNarrowPatternDatabase(benchmark::State& state) {
  const Sensor sensor = loadSensor(assetPath(state.range(0) == 4 ? "sensors/narrow4.json" : "sensors/narrow2.json"));
  const PatternDatabaseOptions options = patternOptionsFor(sensor.nominal, deep());
  std::size_t size = 0, bytes = 0;
  for (auto _ : state) {
    const PatternDatabase db = PatternDatabase::build(deep(), options);
    size = db.size();
    bytes = db.memoryBytes();
  }
  state.counters["patterns"] = static_cast<double>(size);
  state.counters["MB"] = static_cast<double>(bytes) / 1e6;
}
BENCHMARK(BM_BuildNarrowPatternDatabase)->Arg(4)->Arg(2)->Unit(benchmark::kMillisecond)->Iterations(3);

void BM_LoadNarrowPatternDatabaseFromCache(benchmark::State& state) {
  const Sensor sensor = loadSensor(assetPath("sensors/narrow2.json"));
  const PatternDatabaseOptions options = patternOptionsFor(sensor.nominal, deep());
  cachedPatternDatabase(deep(), options, benchCache());
  bool loaded = false;
  for (auto _ : state) benchmark::DoNotOptimize(cachedPatternDatabase(deep(), options, benchCache(), &loaded).size());
  if (!loaded) state.SkipWithError("the cache file was not loaded");
}
BENCHMARK(BM_LoadNarrowPatternDatabaseFromCache)->Unit(benchmark::kMillisecond);

void BM_IdentifyFourDegreeFrame(benchmark::State& state) {
  const auto& w = narrow();
  std::size_t i = 0, solved = 0, tried = 0;
  for (auto _ : state) {
    solved += identifyStars(w.spots[i % w.spots.size()], w.sensor.nominal, deep(), w.database, w.options).solved;
    ++tried;
    ++i;
  }
  state.counters["solved_share"] = static_cast<double>(solved) / static_cast<double>(std::max<std::size_t>(tried, 1));
}
BENCHMARK(BM_IdentifyFourDegreeFrame)->Unit(benchmark::kMillisecond);

// Control: the bundled catalog's 20 deg frames, the same way.
void BM_IdentifyTwentyDegreeFrameControl(benchmark::State& state) {
  static const Sensor sensor = loadSensor(assetPath("sensors/he2016.json"));
  static const StarCatalog bundled = StarCatalog::load(defaultCatalogPath());
  static const PatternDatabase database = PatternDatabase::build(bundled, patternOptionsFor(sensor.nominal, bundled));
  static const std::vector<SpotList> spots = [] {
    std::vector<SpotList> out;
    std::mt19937_64 rng(1);
    for (int i = 0; i < 50; ++i) {
      out.push_back(detectSpots(imageFromFrame(renderFrame(sensor, bundled, randomAttitude(rng), i)), detectOptionsFor(sensor)));
    }
    return out;
  }();
  const IdentifyOptions options = identifyOptionsFor(sensor.nominal, bundled, 0.10);
  std::size_t i = 0;
  for (auto _ : state) benchmark::DoNotOptimize(identifyStars(spots[i++ % spots.size()], sensor.nominal, bundled, database, options).solved);
}
BENCHMARK(BM_IdentifyTwentyDegreeFrameControl)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace starcal

BENCHMARK_MAIN();
