// Identification per frame, pattern-database build, and calibration of 100 frames.
#include <benchmark/benchmark.h>

#include "starcal/calibrate.hpp"
#include "starcal/detect.hpp"
#include "starcal/frames.hpp"
#include "starcal/identify.hpp"
#include "starcal/json_io.hpp"
#include "starcal/real_frames.hpp"
#include "starcal/render.hpp"

#include <filesystem>
#include <unistd.h>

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

// Tracking on the same frames as BM_IdentifyFrame, each hinted by its own lost-in-space attitude
// within 1 deg (a sequence's previous frame at a slow rate), and with its camera estimate (Arg 1,
// as a sequence hints) or without (Arg 0): in one run with BM_IdentifyFrame, for their ratio.
void BM_IdentifyFrameTracking(benchmark::State& state) {
  const auto& w = world();
  const IdentifyOptions options;  // BM_IdentifyFrame's
  std::size_t i = 0;
  for (auto _ : state) {
    const std::size_t k = i++ % w.spots.size();
    if (!w.ids[k].solved) continue;
    benchmark::DoNotOptimize(
        identifyTracking(w.spots[k], w.sensor.nominal, w.catalog,
                         AttitudeHint{w.ids[k].attitude, 1.0,
                                      state.range(0) ? std::optional<CameraModel>(w.ids[k].camera_estimate) : std::nullopt},
                         options)
            .solved);
  }
}
BENCHMARK(BM_IdentifyFrameTracking)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

void BM_Calibrate100Frames(benchmark::State& state) {
  const auto& w = world();
  const auto frames = calibrationFrames(w.ids, w.catalog);
  CalibrationOptions options;
  options.model = state.range(0) ? CalibrationModel::kJoint : CalibrationModel::kPaper;
  CalibrationResult result;
  for (auto _ : state) result = calibrate(frames, w.sensor.nominal, options);
  state.SetLabel(toString(options.model));
  state.counters["pairs"] = result.pairs;
  state.counters["iterations"] = result.iterations;
}
BENCHMARK(BM_Calibrate100Frames)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

// A real 10.2 deg camera (PiFinder, 512x512): the database for a new camera, built and loaded.
// cedar_orion_belt.jpg's camera (assets/real-frames), its focal length 3 % off.
Sensor realCameraSensor() { return sensorFromFocalLength(512, 512, 2888.1 * 1.03 * kAssumedPitchMm, kAssumedPitchMm, "bench"); }
CameraModel realCamera() { return realCameraSensor().nominal; }

void BM_BuildPatternDatabaseTenDegrees(benchmark::State& state) {
  const auto& w = world();
  const PatternDatabaseOptions options = patternOptionsFor(realCamera(), w.catalog);
  std::size_t size = 0;
  for (auto _ : state) size = PatternDatabase::build(w.catalog, options).size();
  state.counters["patterns"] = static_cast<double>(size);
}
BENCHMARK(BM_BuildPatternDatabaseTenDegrees)->Unit(benchmark::kMillisecond);

void BM_LoadPatternDatabaseTenDegreesFromCache(benchmark::State& state) {
  const auto& w = world();
  const PatternDatabaseOptions options = patternOptionsFor(realCamera(), w.catalog);
  const std::string dir = (std::filesystem::temp_directory_path() / ("starcal-bench-" + std::to_string(::getpid()))).string();
  cachedPatternDatabase(w.catalog, options, dir);
  bool loaded = false;
  for (auto _ : state) benchmark::DoNotOptimize(cachedPatternDatabase(w.catalog, options, dir, &loaded).size());
  if (!loaded) state.SkipWithError("the cache file was not loaded");
  std::filesystem::remove_all(dir);
}
BENCHMARK(BM_LoadPatternDatabaseTenDegreesFromCache)->Unit(benchmark::kMillisecond);

// Detect + identify of one real frame in process (image decoded beforehand): cedar_orion_belt.jpg
// of assets/real-frames (or of $STARCAL_REAL_FRAMES).
void BM_RealFrameDetectAndIdentify(benchmark::State& state) {
  const char* env = std::getenv("STARCAL_REAL_FRAMES");
  const std::string path = std::string(env ? env : STARCAL_REAL_FRAMES_DEFAULT) + "/cedar_orion_belt.jpg";
  if (!std::filesystem::exists(path)) {
    state.SkipWithError("no real frames");
    return;
  }
  const auto& w = world();
  const Sensor camera = realCameraSensor();
  const FieldDatabases database(w.catalog, camera.nominal, 0.15, "");
  database.at(0);  // built before timing: this measures the frame, not the database
  const FrameStages stages = FrameStages::forSensor(camera, w.catalog, database, CentroidMethod::kGaussianFit, 0.15);
  const LoadedImage image = loadImage(path);
  bool solved = false;
  for (auto _ : state) solved = stages.solve(image).identification.solved;
  if (!solved) state.SkipWithError("frame not identified");
}
BENCHMARK(BM_RealFrameDetectAndIdentify)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace starcal

BENCHMARK_MAIN();
