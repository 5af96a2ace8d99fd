#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "starcal/detect.hpp"
#include "starcal/detect_eval.hpp"
#include "starcal/json_io.hpp"
#include "starcal/render.hpp"

namespace starcal {
namespace {

constexpr double kBackground = 100.0;

// A synthetic frame: flat background with Gaussian noise and pixel-integrated Gaussian stars.
struct SyntheticFrame {
  Image image;
  std::mt19937_64 rng{1};
  SyntheticFrame(int width, int height, double noise_sigma) {
    image.width = width;
    image.height = height;
    image.pixels.assign(static_cast<std::size_t>(width) * height, static_cast<float>(kBackground));
    std::normal_distribution<double> noise(0.0, noise_sigma);
    if (noise_sigma > 0) {
      for (auto& p : image.pixels) p = static_cast<float>(p + noise(rng));
    }
  }
  void addStar(double x, double y, double flux, double sigma = 1.0, double clip = 0.0) {
    for (int j = int(y) - 8; j <= int(y) + 8; ++j) {
      for (int i = int(x) - 8; i <= int(x) + 8; ++i) {
        if (i < 0 || j < 0 || i >= image.width || j >= image.height) continue;
        float& p = image.pixels[j * image.width + i];
        p = static_cast<float>(p + flux * pixelFraction1d(i, x, sigma) * pixelFraction1d(j, y, sigma));
        if (clip > 0 && p > clip) p = static_cast<float>(clip);
      }
    }
  }
};

const Spot* nearest(const SpotList& list, double x, double y, double radius = 2.0) {
  const Spot* best = nullptr;
  double best_d = radius;
  for (const auto& s : list.spots) {
    const double d = std::hypot(s.x_px - x, s.y_px - y);
    if (d < best_d) {
      best_d = d;
      best = &s;
    }
  }
  return best;
}

TEST(Detect, GaussianFitRecoversSubPixelPositionsIncludingEdgesAndCorners) {
  SyntheticFrame frame(256, 256, 0.0);
  const std::vector<std::pair<double, double>> positions = {
      {100.3, 50.7}, {10.0, 200.25}, {128.5, 128.5}, {2.2, 3.6}, {253.4, 252.9}, {1.1, 128.0}, {200.77, 1.3}};
  for (auto [x, y] : positions) frame.addStar(x, y, 20000.0);
  frame.image.pixels[0] += 0.0f;
  DetectOptions options;
  const SpotList spots = detectSpots(frame.image, options);
  EXPECT_EQ(spots.spots.size(), positions.size());
  for (auto [x, y] : positions) {
    const Spot* s = nearest(spots, x, y);
    ASSERT_NE(s, nullptr) << x << "," << y;
    EXPECT_NEAR(s->x_px, x, 1e-3) << x << "," << y;
    EXPECT_NEAR(s->y_px, y, 1e-3) << x << "," << y;
  }
}

TEST(Detect, GaussianFitHasNoSCurveAcrossSubPixelPhase) {
  double worst = 0.0;
  for (int k = 0; k < 11; ++k) {
    SyntheticFrame frame(64, 64, 0.0);
    const double x = 30.0 + k / 10.0 - 0.5, y = 31.0 + k / 20.0;
    frame.addStar(x, y, 5000.0);
    const SpotList spots = detectSpots(frame.image, {});
    ASSERT_EQ(spots.spots.size(), 1u);
    worst = std::max({worst, std::abs(spots.spots[0].x_px - x), std::abs(spots.spots[0].y_px - y)});
  }
  EXPECT_LT(worst, 1e-4);
}

TEST(Detect, CentreOfGravityHasTheKnownSCurveTheFitAvoids) {
  SyntheticFrame frame(64, 64, 0.0);
  frame.addStar(30.25, 30.0, 5000.0, 0.6);  // a sharp PSF shows the CoG window bias clearly
  DetectOptions cog;
  cog.method = CentroidMethod::kCentreOfGravity;
  cog.psf_sigma_px = 0.6;
  cog.min_neighbour_ratio = 0.05;
  const double cog_error = detectSpots(frame.image, cog).spots.at(0).x_px - 30.25;
  DetectOptions fit = cog;
  fit.method = CentroidMethod::kGaussianFit;
  const double fit_error = detectSpots(frame.image, fit).spots.at(0).x_px - 30.25;
  EXPECT_LT(std::abs(fit_error), 1e-4);
  EXPECT_LT(std::abs(fit_error), std::abs(cog_error));
}

TEST(Detect, HotPixelIsRejectedButStarBesideItIsKeptAndUnbiased) {
  SyntheticFrame frame(128, 128, 2.0);
  frame.image.pixels[40 * 128 + 40] += 800.0f;  // isolated hot pixel
  frame.addStar(80.3, 80.6, 8000.0);
  frame.image.pixels[80 * 128 + 83] += 800.0f;  // hot pixel on the star's wing
  const SpotList spots = detectSpots(frame.image, {});
  ASSERT_EQ(spots.spots.size(), 1u);
  EXPECT_NEAR(spots.spots[0].x_px, 80.3, 0.05);
  EXPECT_NEAR(spots.spots[0].y_px, 80.6, 0.05);
}

TEST(Detect, SaturatedStarIsFlaggedAndCentredFromItsWings) {
  SyntheticFrame frame(128, 128, 2.0);
  frame.addStar(60.4, 70.2, 300000.0, 1.2, 4095.0);
  DetectOptions options;
  options.saturation_adu = 4095.0;
  options.psf_sigma_px = 1.2;
  const SpotList spots = detectSpots(frame.image, options);
  ASSERT_EQ(spots.spots.size(), 1u);
  EXPECT_TRUE(spots.spots[0].saturated);
  EXPECT_NEAR(spots.spots[0].x_px, 60.4, 0.05);
  EXPECT_NEAR(spots.spots[0].y_px, 70.2, 0.05);
}

TEST(Detect, TwoTouchingStarsAreSplitAndFlaggedAsBlended) {
  SyntheticFrame frame(128, 128, 2.0);
  frame.addStar(60.0, 60.0, 20000.0);
  frame.addStar(64.5, 61.0, 8000.0);
  const SpotList spots = detectSpots(frame.image, {});
  ASSERT_EQ(spots.spots.size(), 2u);
  EXPECT_TRUE(spots.spots[0].blended);
  EXPECT_TRUE(spots.spots[1].blended);
  const Spot* bright = nearest(spots, 60.0, 60.0, 0.3);
  const Spot* faint = nearest(spots, 64.5, 61.0, 0.3);
  ASSERT_NE(bright, nullptr);
  ASSERT_NE(faint, nullptr);
  EXPECT_GT(bright->flux, faint->flux);
}

// A faint star 4-5 px from one five times brighter: measured apart, each fitted once both are
// modelled together, the faint one not pulled onto the bright one.
TEST(Detect, UnequalPairAFewPixelsApartIsFittedTogetherNotMerged) {
  double worst_faint = 0.0, worst_bright = 0.0;
  for (int k = 0; k < 8; ++k) {
    SyntheticFrame frame(128, 128, 1.5);
    frame.rng.seed(100 + k);
    const double angle = k * 0.785398;
    const double x0 = 60.3, y0 = 61.7, x1 = x0 + 4.5 * std::cos(angle), y1 = y0 + 4.5 * std::sin(angle);
    frame.addStar(x0, y0, 10000.0);
    frame.addStar(x1, y1, 2000.0);
    DetectOptions options;
    options.gain_e_per_adu = 5.0;
    const SpotList spots = detectSpots(frame.image, options);
    ASSERT_EQ(spots.spots.size(), 2u) << "angle " << angle;
    const Spot* bright = nearest(spots, x0, y0, 0.5);
    const Spot* faint = nearest(spots, x1, y1, 0.5);
    ASSERT_NE(bright, nullptr) << "angle " << angle;
    ASSERT_NE(faint, nullptr) << "angle " << angle;
    EXPECT_TRUE(bright->blended && faint->blended);
    worst_bright = std::max(worst_bright, std::hypot(bright->x_px - x0, bright->y_px - y0));
    worst_faint = std::max(worst_faint, std::hypot(faint->x_px - x1, faint->y_px - y1));
    EXPECT_NEAR(faint->flux / bright->flux, 0.2, 0.03);
  }
  EXPECT_LT(worst_bright, 0.05);
  EXPECT_LT(worst_faint, 0.15);
}

TEST(Detect, EmptyBlackUniformAndPureNoiseFramesGiveNoSpots) {
  Image black{512, 512, std::vector<float>(512 * 512, 0.0f)};
  EXPECT_TRUE(detectSpots(black, {}).spots.empty());
  Image bright{512, 512, std::vector<float>(512 * 512, 4095.0f)};
  DetectOptions saturating;
  saturating.saturation_adu = 4095.0;
  EXPECT_TRUE(detectSpots(bright, saturating).spots.empty());
  Image empty;
  EXPECT_TRUE(detectSpots(empty, {}).spots.empty());
  int false_spots = 0;
  for (int seed = 0; seed < 5; ++seed) {
    SyntheticFrame noise(1024, 1024, 3.0);
    noise.rng.seed(seed);
    false_spots += static_cast<int>(detectSpots(noise.image, {}).spots.size());
  }
  EXPECT_EQ(false_spots, 0);
}

TEST(Detect, BackgroundModelFollowsAGradient) {
  SyntheticFrame frame(512, 512, 2.0);
  for (int y = 0; y < 512; ++y) {
    for (int x = 0; x < 512; ++x) frame.image.pixels[y * 512 + x] += static_cast<float>(0.1 * x);
  }
  const BackgroundModel model = estimateBackground(frame.image, 64);
  EXPECT_NEAR(model.levelAt(32, 200), kBackground + 3.2, 0.5);
  EXPECT_NEAR(model.levelAt(480, 200), kBackground + 48.0, 0.5);
  // Within one 64 px tile the ramp spans 6.4 ADU, which adds 6.4/sqrt(12) to the noise.
  EXPECT_NEAR(model.noiseAt(256, 256), std::sqrt(4.0 + 6.4 * 6.4 / 12.0), 0.2);
}

// Backgrounds change slowly, so each tile starts from its neighbour's estimate; a sharp step
// (a bright edge, a stray-light boundary) must not fool it.
TEST(Detect, BackgroundModelFollowsAStepBetweenTiles) {
  SyntheticFrame frame(512, 512, 2.0);
  for (int y = 0; y < 512; ++y) {
    for (int x = 256; x < 512; ++x) frame.image.pixels[y * 512 + x] += 60.0f;  // 30 sigma
  }
  const BackgroundModel model = estimateBackground(frame.image, 64);
  for (int ty = 0; ty < model.tiles_y; ++ty) {
    for (int tx = 0; tx < model.tiles_x; ++tx) {
      const double expected = kBackground + (tx >= 4 ? 60.0 : 0.0);
      EXPECT_NEAR(model.level[ty * model.tiles_x + tx], expected, 0.5) << tx << "," << ty;
      EXPECT_NEAR(model.noise[ty * model.tiles_x + tx], 2.0, 0.4) << tx << "," << ty;
    }
  }
}

// A rendered frame as its 16-bit counts and as float: the fast path must be the same detector.
TEST(Detect, SixteenBitCountsGiveExactlyTheSpotsOfTheFloatFrame) {
  const Sensor sensor = loadSensor(assetPath("sensors/he2016.json"));
  const StarCatalog catalog = StarCatalog::load(defaultCatalogPath());
  std::mt19937_64 rng(5);
  for (CentroidMethod method : {CentroidMethod::kGaussianFit, CentroidMethod::kCentreOfGravity}) {
    const DetectOptions options = detectOptionsFor(sensor, method);
    for (int i = 0; i < 3; ++i) {
      const RenderedFrame frame = renderFrame(sensor, catalog, randomAttitude(rng), 40 + i);
      const SpotList from_counts = detectSpots(countsFromFrame(frame), options);
      const SpotList from_float = detectSpots(imageFromFrame(frame), options);
      ASSERT_GT(from_counts.spots.size(), 20u);
      ASSERT_EQ(from_counts.spots.size(), from_float.spots.size());
      EXPECT_EQ(from_counts.background_adu, from_float.background_adu);
      for (std::size_t k = 0; k < from_counts.spots.size(); ++k) {
        EXPECT_EQ(from_counts.spots[k].x_px, from_float.spots[k].x_px);
        EXPECT_EQ(from_counts.spots[k].y_px, from_float.spots[k].y_px);
        EXPECT_EQ(from_counts.spots[k].flux, from_float.spots[k].flux);
        EXPECT_EQ(from_counts.spots[k].npix, from_float.spots[k].npix);
      }
    }
  }
}

TEST(Detect, CrlbFormulaMatchesMortensen) {
  // Shot-noise limit with no background: var = s_a^2 / N * 16/9.
  EXPECT_NEAR(centroidCrlbVariance(1.0, 1000.0, 0.0), (1.0 + 1.0 / 12.0) / 1000.0 * 16.0 / 9.0, 1e-15);
}

TEST(Detect, AccuracyAgainstRenderTruthOnASeededBatch) {
  const Sensor sensor = loadSensor(assetPath("sensors/he2016.json"));
  const StarCatalog catalog = StarCatalog::load(defaultCatalogPath());
  const DetectOptions options = detectOptionsFor(sensor);
  std::mt19937_64 rng(77);
  std::vector<FrameDetection> frames;
  for (int i = 0; i < 20; ++i) {
    RenderedFrame frame = renderFrame(sensor, catalog, randomAttitude(rng), 1000 + i);
    frames.push_back({frame.truth, detectSpots(countsFromFrame(frame), options)});
  }
  const DetectionEvaluation evaluation = evaluateDetection(frames);
  EXPECT_GE(evaluation.completenessSnrGe10(), 0.98);
  EXPECT_LE(evaluation.falseDetectionsPerFrame(), 0.5);
  const CentroidAccuracy& centroid = evaluation.centroid_snr_ge_20;
  EXPECT_LE(centroid.rms_per_axis_px, 0.035);
  EXPECT_LE(std::abs(centroid.bias_x_px), 0.005);
  EXPECT_LE(std::abs(centroid.bias_y_px), 0.005);
  for (const auto& [bin, accuracy] : evaluation.by_snr) {
    if (accuracy.stars >= 100) {
      EXPECT_LE(accuracy.rmsOverCrlb(), 1.3) << bin.bin;
    }
  }
  // The JSON carries the same numbers under the documented names.
  const nlohmann::json json = toJson(evaluation);
  EXPECT_EQ(json["completeness_snr_ge_10"].get<double>(), evaluation.completenessSnrGe10());
  EXPECT_EQ(json["centroid_snr_ge_20"]["rms_per_axis_px"].get<double>(), centroid.rms_per_axis_px);
  EXPECT_EQ(json["by_snr"].size(), evaluation.by_snr.size());
}

// A campaign's shards are evaluated as one from their summaries' JSON: counts add exactly,
// centroid statistics pool over their stars as if evaluated together, examples are numbered
// by frame in the whole.
TEST(Detect, EvaluationsOfConsecutiveFramesCombineFromTheirJsonAsOne) {
  const Sensor sensor = loadSensor(assetPath("sensors/he2016.json"));
  const StarCatalog catalog = StarCatalog::load(defaultCatalogPath());
  const DetectOptions options = detectOptionsFor(sensor);
  std::mt19937_64 rng(78);
  std::vector<FrameDetection> frames;
  for (int i = 0; i < 9; ++i) {
    RenderedFrame frame = renderFrame(sensor, catalog, randomAttitude(rng), 2000 + i);
    frames.push_back({frame.truth, detectSpots(countsFromFrame(frame), options)});
  }
  // A missed star in the last frame: the example keeps its frame number in the whole.
  frames[8].spots.spots.erase(frames[8].spots.spots.begin());
  const DetectionEvaluation whole = evaluateDetection(frames);
  std::vector<DetectionEvaluation> parts;
  for (int k = 0; k < 3; ++k) {
    const std::vector<FrameDetection> part(frames.begin() + 3 * k, frames.begin() + 3 * (k + 1));
    parts.push_back(detectionEvaluationFromJson(toJson(evaluateDetection(part)), "part.json"));
  }
  const DetectionEvaluation combined = combineDetections(parts);
  EXPECT_EQ(combined.frames, 9);
  EXPECT_EQ(combined.truth_stars, whole.truth_stars);
  EXPECT_EQ(combined.detected, whole.detected);
  EXPECT_EQ(combined.false_detections, whole.false_detections);
  EXPECT_EQ(combined.found_snr_ge_10, whole.found_snr_ge_10);
  const auto close = [](double a, double b) { return std::abs(a - b) <= 1e-12 * std::max(std::abs(a), std::abs(b)) + 1e-300; };
  EXPECT_TRUE(close(combined.centroid_snr_ge_20.rms_per_axis_px, whole.centroid_snr_ge_20.rms_per_axis_px));
  EXPECT_TRUE(close(combined.centroid_snr_ge_20.bias_x_px, whole.centroid_snr_ge_20.bias_x_px));
  EXPECT_TRUE(close(combined.centroid_snr_ge_20.crlb_per_axis_px, whole.centroid_snr_ge_20.crlb_per_axis_px));
  for (std::size_t b = 0; b < whole.by_snr.size(); ++b) {
    EXPECT_EQ(combined.by_snr[b].completeness.found, whole.by_snr[b].completeness.found);
    EXPECT_TRUE(close(combined.by_snr[b].centroid.rms_per_axis_px, whole.by_snr[b].centroid.rms_per_axis_px)) << b;
  }
  for (std::size_t b = 0; b < whole.s_curve_y.size(); ++b) {
    EXPECT_EQ(combined.s_curve_y[b].stars, whole.s_curve_y[b].stars);
    EXPECT_TRUE(close(combined.s_curve_y[b].mean_error_px, whole.s_curve_y[b].mean_error_px)) << b;
    EXPECT_TRUE(close(combined.s_curve_y[b].standard_error_px, whole.s_curve_y[b].standard_error_px)) << b;
  }
  ASSERT_EQ(combined.missed_snr_ge_10.size(), whole.missed_snr_ge_10.size());
  for (std::size_t k = 0; k < whole.missed_snr_ge_10.size(); ++k) {
    EXPECT_EQ(combined.missed_snr_ge_10[k].frame, whole.missed_snr_ge_10[k].frame);
    EXPECT_EQ(combined.missed_snr_ge_10[k].catalog_id, whole.missed_snr_ge_10[k].catalog_id);
  }
  EXPECT_TRUE(close(combined.s_curve_max_abs_px, whole.s_curve_max_abs_px));
}

// A sensor whose noise comes in single-pixel spikes (a high-gain CMOS at short exposure: a tenth
// of its pixels several sigma up, clipped at black): thresholds on single pixels would find
// thousands of noise "spots". Such a frame is searched on the image smoothed by the PSF, and its
// stars come first.
Image spikyFrame(bool spikes, std::vector<Eigen::Vector2d>& stars) {
  std::mt19937_64 rng(77);
  std::normal_distribution<double> gaussian(0.0, 1.0);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::exponential_distribution<double> spike(1.0 / 8.0);
  Image image{400, 300, std::vector<float>(400 * 300)};
  for (auto& p : image.pixels) {
    double v = 2.0 + gaussian(rng);
    if (spikes && uniform(rng) < 0.12) v += spike(rng);
    p = static_cast<float>(std::round(std::max(0.0, v)));
  }
  stars.clear();
  for (int k = 0; k < 12; ++k) {
    const Eigen::Vector2d at(30.0 + 340.0 * uniform(rng), 30.0 + 240.0 * uniform(rng));
    stars.push_back(at);
    const double amplitude = 25.0 + 10.0 * k;
    for (int y = static_cast<int>(at.y()) - 6; y <= static_cast<int>(at.y()) + 6; ++y) {
      for (int x = static_cast<int>(at.x()) - 6; x <= static_cast<int>(at.x()) + 6; ++x) {
        const double r2 = (x - at.x()) * (x - at.x()) + (y - at.y()) * (y - at.y());
        image.pixels[static_cast<std::size_t>(y) * image.width + x] += static_cast<float>(std::round(amplitude * std::exp(-0.5 * r2 / 1.44)));
      }
    }
  }
  return image;
}

TEST(Detect, NoiseInSinglePixelSpikesIsSearchedOnTheSmoothedImageAndTheStarsComeFirst) {
  std::vector<Eigen::Vector2d> stars;
  DetectOptions options;
  options.psf_sigma_px = 1.2;
  options.min_noise_adu = 1.0;  // an integer file
  const SpotList spiky = detectSpots(spikyFrame(true, stars), options);
  EXPECT_NE(spiky.note.find("spikes"), std::string::npos) << spiky.note;
  ASSERT_GE(spiky.spots.size(), stars.size());
  int found_first = 0;
  for (std::size_t i = 0; i < stars.size(); ++i) {
    for (const auto& star : stars) found_first += std::hypot(spiky.spots[i].x_px - star.x(), spiky.spots[i].y_px - star.y()) < 0.5;
  }
  EXPECT_EQ(found_first, static_cast<int>(stars.size())) << "the brightest spots are the stars, centred to 0.5 px";
  // Gaussian noise alone is detected as always.
  const SpotList plain = detectSpots(spikyFrame(false, stars), options);
  EXPECT_TRUE(plain.note.empty()) << plain.note;
}

}  // namespace
}  // namespace starcal
