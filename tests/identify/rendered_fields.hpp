#pragma once
// Rendered frames of one sensor file identified from its nominal camera (its focal length
// scaled by focal_factor), evaluated against their truth: how the field tests read a sensor.
#include <random>
#include <string>
#include <vector>

#include "starcal/deep_catalog.hpp"
#include "starcal/detect.hpp"
#include "starcal/identify.hpp"
#include "starcal/identify_eval.hpp"
#include "starcal/json_io.hpp"
#include "starcal/render.hpp"

namespace starcal::testing_support {

inline IdentifyEvaluation renderAndIdentify(const Sensor& sensor, const StarCatalog& catalog, const std::string& cache_dir,
                                            int frames, std::uint64_t seed, double focal_factor = 1.0) {
  CameraModel believed = sensor.nominal;
  believed.focal_mm *= focal_factor;
  const FieldDatabases databases(catalog, believed, 0.10, cache_dir);
  const IdentifyOptions options = identifyOptionsFor(believed, catalog, 0.10);
  const DetectOptions detect = detectOptionsFor(sensor);
  std::mt19937_64 rng(seed);
  std::vector<FrameIdentification> results;
  for (int i = 0; i < frames; ++i) {
    const RenderedFrame frame = renderFrame(sensor, catalog, randomAttitude(rng), seed * 1000 + i);
    const SpotList spots = detectSpots(imageFromFrame(frame), detect);
    results.push_back({frame.truth, identifyStars(spots, believed, catalog, databases, options)});
  }
  return evaluateIdentification(results);
}

}  // namespace starcal::testing_support
