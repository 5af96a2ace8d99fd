// Identification per frame, pattern-database build, and calibration of 100 frames.
#include <benchmark/benchmark.h>

#include "starcal/calibrate.hpp"
#include "starcal/detect.hpp"
#include "starcal/identify.hpp"
#include "starcal/json_io.hpp"
#include "starcal/render.hpp"

namespace starcal {
namespace {

struct World {
  Sensor sensor = loadSensor(assetPath("sensors/he2016.json"));
  StarCatalog catalog = StarCatalog::load(defaultCatalogPath());
  PatternDatabase database = PatternDatabase::build(catalog, {});
  std::vector<SpotList> spots;
  std::vector<Identification> ids;
  World() {
    const DetectOptions detect = detectOptionsFor(sensor);
    std::mt19937_64 rng(1);
    for (int i = 0; i < 100; ++i) {
      spots.push_back(detectSpots(imageFromFrame(renderFrame(sensor, catalog, randomAttitude(rng), i)), detect));
      ids.push_back(identifyStars(spots.back(), sensor.nominal, catalog, database));
    }
  }
};

const World& world() {
  static const World w;
  return w;
}

void BM_BuildPatternDatabase(benchmark::State& state) {
  const auto& w = world();
  for (auto _ : state) benchmark::DoNotOptimize(PatternDatabase::build(w.catalog, {}).size());
}
BENCHMARK(BM_BuildPatternDatabase)->Unit(benchmark::kMillisecond);

void BM_IdentifyFrame(benchmark::State& state) {
  const auto& w = world();
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(identifyStars(w.spots[i % w.spots.size()], w.sensor.nominal, w.catalog, w.database).solved);
    ++i;
  }
}
BENCHMARK(BM_IdentifyFrame)->Unit(benchmark::kMillisecond);

void BM_Calibrate100Frames(benchmark::State& state) {
  const auto& w = world();
  const auto frames = calibrationFrames(w.ids, w.catalog);
  CalibrationOptions options;
  options.model = state.range(0) ? CalibrationModel::kJoint : CalibrationModel::kPaper;
  int pairs = 0;
  for (auto _ : state) pairs = calibrate(frames, w.sensor.nominal, options).pairs;
  state.SetLabel(toString(options.model));
  state.counters["pairs"] = pairs;
}
BENCHMARK(BM_Calibrate100Frames)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace starcal

BENCHMARK_MAIN();
