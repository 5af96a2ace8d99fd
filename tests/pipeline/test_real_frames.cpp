// Real night-sky frames (../shared/real-frames beside the checkout, or $STARCAL_REAL_FRAMES):
// every frame the reference solved is either identified correctly or refused, never wrong.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <random>

#include <unistd.h>

#include "starcal/identify.hpp"
#include "starcal/identify_eval.hpp"
#include "starcal/real_frames.hpp"

namespace starcal {
namespace {

std::string realFramesDir() {
  if (const char* dir = std::getenv("STARCAL_REAL_FRAMES")) return dir;
  return STARCAL_REAL_FRAMES_DEFAULT;
}

std::string freshCacheDir() {
  const auto dir = std::filesystem::temp_directory_path() / ("starcal-real-test-" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  return dir.string();
}

#define SKIP_WITHOUT_REAL_FRAMES()                                                                 \
  if (!std::filesystem::exists(realFramesDir() + "/INDEX.md")) {                                  \
    GTEST_SKIP() << "no real frames at " << realFramesDir() << " (set STARCAL_REAL_FRAMES to run)"; \
  }

TEST(RealFrames, SolvedFramesAreRightOrRefusedAndTheNegativeFrameIsRefused) {
  SKIP_WITHOUT_REAL_FRAMES();
  const StarCatalog catalog = StarCatalog::load(defaultCatalogPath());
  RealEvalOptions options;
  options.cache_dir = freshCacheDir();
  options.groups = {{"pifinder_orion_bad", "pifinder_pifinder_debug", "pifinder_pifinder_debug_01"}};
  const RealEvaluation evaluation = evaluateRealFrames(realFramesDir(), catalog, options);
  EXPECT_EQ(evaluation.wrong_frames, 0) << evaluation.text();
  EXPECT_EQ(evaluation.refused_negatives, evaluation.negatives);
  // 16 of 17 on the day this was written (cedar_tree: a lit tree fills half the frame).
  EXPECT_GE(evaluation.identified, evaluation.solvable - 2) << evaluation.text();
  for (const auto& frame : evaluation.frames) {
    if (!frame.solved || !frame.reference_solved) continue;
    // The image centre within 1.5 pixels' angle of the independent solve.
    EXPECT_LT(frame.centre_error_px, 1.5) << frame.image;
    EXPECT_EQ(frame.wrong, 0) << frame.image;
  }
  ASSERT_EQ(evaluation.groups.size(), 1u);
  EXPECT_TRUE(evaluation.groups[0].calibrated) << evaluation.groups[0].reason;
  EXPECT_LT(std::abs(evaluation.groups[0].focal_error_percent), 0.1);
  std::filesystem::remove_all(options.cache_dir);
}

// Three negatives made from a real frame: its spots mirrored, the same spots told to belong to a
// camera of half the focal length, and as many spots at random places.
TEST(RealFrames, MirroredForeignAndRandomSpotsAreRefused) {
  SKIP_WITHOUT_REAL_FRAMES();
  const StarCatalog catalog = StarCatalog::load(defaultCatalogPath());
  const std::string image_path = realFramesDir() + "/pifinder_orion_bad.png";
  const ReferenceSolve reference = loadReferenceSolve(realFramesDir() + "/pifinder_orion_bad.reference.json");
  const double pitch = 0.005;
  const CameraModel nominal =
      sensorFromFocalLength(512, 512, reference.focal_px * pitch, pitch, "test").nominal;
  const std::string cache = freshCacheDir();
  const PatternDatabase database = cachedPatternDatabase(catalog, patternOptionsFor(nominal), cache);
  const IdentifyOptions options = identifyOptionsFor(nominal, 0.15);
  const RealFrameResult real = identifyRealFrame(loadImage(image_path), nominal, catalog, database, options);
  ASSERT_TRUE(real.identification.solved) << real.identification.reason;

  SpotList mirrored = real.spots;
  perturbSpots(mirrored, {0.0, 0, true}, 1);
  EXPECT_FALSE(identifyStars(mirrored, nominal, catalog, database, options).solved);

  CameraModel other = nominal;
  other.focal_mm *= 0.5;
  const PatternDatabase other_database = cachedPatternDatabase(catalog, patternOptionsFor(other), cache);
  EXPECT_FALSE(identifyStars(real.spots, other, catalog, other_database, identifyOptionsFor(other, 0.15)).solved);

  SpotList random = real.spots;
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> x(0.0, 511.0);
  for (auto& spot : random.spots) spot = {x(rng), x(rng), spot.flux, spot.peak, spot.snr, spot.npix};
  EXPECT_FALSE(identifyStars(random, nominal, catalog, database, options).solved);
  std::filesystem::remove_all(cache);
}

}  // namespace
}  // namespace starcal
