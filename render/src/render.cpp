#include "starcal/render.hpp"

#include <algorithm>
#include <cmath>
#include <random>

#include "clutter.hpp"
#include "starcal/random.hpp"
#include "starcal/sky.hpp"

namespace starcal {
namespace {

double normalCdf(double z) { return 0.5 * std::erfc(-z / std::sqrt(2.0)); }

// Exact distribution of the ADC count of a pixel holding only background (Poisson electrons,
// Gaussian read noise, rounding, clipping), sampled by inverse CDF with a guide table. Sampling
// a million pixels this way costs one uniform each instead of a Poisson and a normal draw.
class BackgroundSampler {
 public:
  BackgroundSampler(double mean_electrons, double read_noise_e, double gain, double bias, int max_adu) {
    const int n_high = static_cast<int>(mean_electrons + 12.0 * std::sqrt(mean_electrons) + 20.0);
    const double spread = read_noise_e / gain;
    low_ = std::max(0, static_cast<int>(std::floor(bias - 8.0 * spread - 1.0)));
    const int high = std::min(max_adu, static_cast<int>(std::ceil(bias + n_high / gain + 8.0 * spread + 1.0)));
    std::vector<double> pmf(high - low_ + 1, 0.0);
    double poisson = std::exp(-mean_electrons);  // P(n = 0)
    for (int n = 0; n <= n_high; ++n) {
      if (n > 0) poisson *= mean_electrons / n;
      const double centre_adu = n / gain + bias;
      if (read_noise_e <= 0.0) {
        const int k = std::clamp(static_cast<int>(std::floor(centre_adu + 0.5)), low_, high);
        pmf[k - low_] += poisson;
        continue;
      }
      for (int k = low_; k <= high; ++k) {
        const double upper = k == high ? 1.0 : normalCdf((k + 0.5 - centre_adu) / spread);
        const double lower = k == low_ ? 0.0 : normalCdf((k - 0.5 - centre_adu) / spread);
        pmf[k - low_] += poisson * (upper - lower);
      }
    }
    // 32-bit thresholds: a uniform 32-bit integer u picks the first k with u < threshold[k].
    double total = 0.0;
    for (double p : pmf) total += p;
    thresholds_.resize(pmf.size());
    double cumulative = 0.0;
    for (std::size_t i = 0; i < pmf.size(); ++i) {
      cumulative += pmf[i] / total;
      thresholds_[i] = static_cast<std::uint64_t>(std::min(cumulative, 1.0) * 4294967296.0);
    }
    thresholds_.back() = 4294967296ULL;
    guide_.resize(kGuideSize);
    std::size_t index = 0;
    for (std::uint64_t g = 0; g < kGuideSize; ++g) {
      while (thresholds_[index] <= (g << kGuideShift)) ++index;
      guide_[g] = static_cast<std::uint32_t>(index);
    }
  }

  std::uint16_t sample(std::uint32_t u) const {
    std::size_t index = guide_[u >> kGuideShift];
    while (thresholds_[index] <= u) ++index;
    return static_cast<std::uint16_t>(low_ + static_cast<int>(index));
  }

 private:
  static constexpr int kGuideShift = 22;
  static constexpr std::uint64_t kGuideSize = 1ULL << (32 - kGuideShift);
  int low_ = 0;
  std::vector<std::uint64_t> thresholds_;
  std::vector<std::uint32_t> guide_;
};

// Star positions along the exposure (mid-exposure first), for motion smear.
std::vector<Eigen::Vector2d> smearTrack(const CameraModel& camera, const Eigen::Vector3d& bearing,
                                        const Eigen::Vector3d& rate_rad_s, double exposure_s,
                                        double sigma_px, bool enabled) {
  const auto mid = pixelFromBearing(camera, bearing);
  if (!mid) return {};
  const double angle = rate_rad_s.norm() * exposure_s;
  const double length_px = angle * camera.focal_mm / camera.pitch_mm;
  if (!enabled || length_px < 0.05 * sigma_px) return {*mid};
  const int steps = 2 * static_cast<int>(std::ceil(length_px / (0.2 * sigma_px))) + 1;
  std::vector<Eigen::Vector2d> track;
  for (int s = 0; s < steps; ++s) {
    const double t = (static_cast<double>(s) / (steps - 1) - 0.5) * exposure_s;
    // The camera turns by rate*t; a fixed star appears turned the other way.
    const Eigen::Vector3d turn = -rate_rad_s * t;
    const Eigen::AngleAxisd rotation(turn.norm(), turn.norm() > 0 ? turn.normalized() : Eigen::Vector3d::UnitZ());
    if (const auto p = pixelFromBearing(camera, rotation * bearing)) track.push_back(*p);
  }
  return track;
}

// Adds a star's expected electrons to `signal`, recording newly touched pixels.
void depositStar(const std::vector<Eigen::Vector2d>& track, double electrons, double sigma, int width,
                 int height, std::vector<float>& signal, std::vector<std::uint8_t>& touched,
                 std::vector<std::size_t>& touched_list) {
  const int half = static_cast<int>(std::ceil(5.0 * sigma)) + 1;
  const double share = electrons / static_cast<double>(track.size());
  std::vector<double> fx(2 * half + 1), fy(2 * half + 1);
  for (const auto& position : track) {
    const int x0 = static_cast<int>(std::lround(position.x())) - half;
    const int y0 = static_cast<int>(std::lround(position.y())) - half;
    for (int k = 0; k <= 2 * half; ++k) {
      fx[k] = pixelFraction1d(x0 + k, position.x(), sigma);
      fy[k] = pixelFraction1d(y0 + k, position.y(), sigma);
    }
    for (int j = 0; j <= 2 * half; ++j) {
      const int y = y0 + j;
      if (y < 0 || y >= height) continue;
      for (int i = 0; i <= 2 * half; ++i) {
        const int x = x0 + i;
        if (x < 0 || x >= width) continue;
        const std::size_t index = static_cast<std::size_t>(y) * width + x;
        signal[index] += static_cast<float>(share * fx[i] * fy[j]);
        if (!touched[index]) {
          touched[index] = 1;
          touched_list.push_back(index);
        }
      }
    }
  }
}

std::uint16_t digitise(double electrons, double gain, double bias, int max_adu) {
  const double adu = std::floor(electrons / gain + bias + 0.5);
  return static_cast<std::uint16_t>(std::clamp(adu, 0.0, static_cast<double>(max_adu)));
}

}  // namespace

double pixelFraction1d(double pixel, double centre, double sigma) {
  const double scale = 1.0 / (sigma * std::sqrt(2.0));
  return 0.5 * (std::erf((pixel + 0.5 - centre) * scale) - std::erf((pixel - 0.5 - centre) * scale));
}

std::uint64_t frameSeed(std::uint64_t base_seed, int frame_index) {
  // splitmix64 of the pair: nearby seeds and indices give unrelated streams.
  std::uint64_t z = base_seed * 0x9E3779B97F4A7C15ULL + static_cast<std::uint64_t>(frame_index) + 1;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

std::vector<std::size_t> hotPixelIndices(const Detector& detector, int width, int height, std::optional<int> count) {
  const std::size_t total = static_cast<std::size_t>(width) * height;
  std::mt19937_64 rng(detector.hot_pixel_seed);
  std::vector<std::size_t> indices;
  if (!count) {
    // The sensor's pattern as it always was: its fraction drawn, repeats merged.
    const auto drawn = static_cast<std::size_t>(std::llround(detector.hot_pixel_fraction * total));
    for (std::size_t i = 0; i < drawn; ++i) indices.push_back(rng() % total);
    std::sort(indices.begin(), indices.end());
    indices.erase(std::unique(indices.begin(), indices.end()), indices.end());
    return indices;
  }
  const std::size_t wanted = std::min(static_cast<std::size_t>(std::max(0, *count)), total);
  std::vector<std::uint8_t> taken(total, 0);
  while (indices.size() < wanted) {
    const std::size_t index = rng() % total;
    if (!taken[index]) indices.push_back(index);
    taken[index] = 1;
  }
  std::sort(indices.begin(), indices.end());
  return indices;
}

namespace {

// Aberration and refraction move a star by at most 0.6 deg (refraction at the horizon, 35'):
// the catalog's stars are looked for this much beyond the detector, then placed where the
// observed sky puts them.
constexpr double kLargestSkyShiftRad = 0.6 * M_PI / 180.0;

// The stars of the frame, where `sky` (if any) shows them; a star's catalog place kept aside.
struct PlacedStar {
  VisibleStar star;
  std::optional<Eigen::Vector2d> catalog_pixel;
};
std::vector<PlacedStar> placedStars(const StarCatalog& catalog, const CameraModel& camera, const Attitude& attitude,
                                    double faintest_mag, double margin_px, const std::optional<Observation>& sky) {
  std::vector<PlacedStar> placed;
  if (!sky) {
    for (const auto& star : catalog.starsOnDetector(camera, attitude, faintest_mag, margin_px)) placed.push_back({star, {}});
    return placed;
  }
  const ObservedSky observed(*sky);
  const Eigen::Matrix3d rotation = cameraFromInertial(attitude);
  const double widened_px = margin_px + kLargestSkyShiftRad * camera.focal_mm / camera.pitch_mm;
  for (const auto& star : catalog.starsOnDetector(camera, attitude, faintest_mag, widened_px)) {
    const Eigen::Vector3d direction = observed.observedDirection(catalog.stars()[star.catalog_index].unit);
    if (observed.onGround() && direction.dot(observed.zenith()) <= 0.0) continue;  // below the horizon
    const Eigen::Vector3d bearing = rotation * direction;
    const auto ideal = idealFromBearing(camera, bearing);
    if (!ideal) continue;
    const Eigen::Vector2d pixel = pixelFromPrincipalMm(camera, distortedFromIdeal(camera, *ideal));
    if (pixel.x() < -0.5 - margin_px || pixel.y() < -0.5 - margin_px || pixel.x() > camera.width_px - 0.5 + margin_px ||
        pixel.y() > camera.height_px - 0.5 + margin_px) {
      continue;
    }
    placed.push_back({{star.catalog_index, pixel, pixelFromPrincipalMm(camera, *ideal), bearing}, star.pixel});
  }
  return placed;
}

}  // namespace

RenderedFrame renderFrame(const Sensor& sensor, const StarCatalog& catalog, const Attitude& attitude,
                          std::uint64_t seed, const RenderOptions& options) {
  const CameraModel& camera = sensor.truth;
  const Detector& detector = sensor.detector;
  const int width = camera.width_px;
  const int height = camera.height_px;
  const std::size_t pixel_count = static_cast<std::size_t>(width) * height;
  const int max_adu = (1 << detector.adc_bits) - 1;
  const double exposure = sensor.photometry.exposure_s;
  const double background_e = backgroundElectronsPerPixel(sensor);
  FastRng rng(seed);

  RenderedFrame frame;
  frame.width = width;
  frame.height = height;
  FrameTruth& truth = frame.truth;
  truth.sensor = sensor.name;
  truth.true_camera = camera;
  truth.nominal_camera = sensor.nominal;
  truth.attitude = attitude;
  truth.seed = seed;
  truth.psf_sigma_px = detector.psf_sigma_px;
  truth.background_e_per_px = background_e;
  truth.read_noise_e = detector.read_noise_e;
  truth.gain_e_per_adu = detector.gain_e_per_adu;
  truth.bias_adu = detector.bias_adu;
  truth.sky = options.sky;
  if (sensor.angular_rate_deg_per_s.norm() > 0.0 || options.sequence_time_s) {
    truth.motion = FrameMotion{sensor.angular_rate_deg_per_s, exposure, options.sequence_time_s.value_or(0.0)};
  }
  if (options.clutter.given()) truth.clutter = options.clutter;

  // Expected star electrons, only where stars are (a few thousand pixels).
  std::vector<float> signal(pixel_count, 0.0f);
  std::vector<std::uint8_t> touched(pixel_count, 0);
  std::vector<std::size_t> touched_list;
  const double margin_px = 5.0 * detector.psf_sigma_px + 2.0;
  const Eigen::Vector3d rate = sensor.angular_rate_deg_per_s * kDegToRad;
  for (const auto& [star, catalog_pixel] :
       placedStars(catalog, camera, attitude, options.faintest_mag, margin_px, options.sky)) {
    const CatalogStar& entry = catalog.stars()[star.catalog_index];
    const double electrons = electronsFromMagnitude(sensor.photometry, entry.vmag);
    const auto track = smearTrack(camera, star.bearing, rate, exposure, detector.psf_sigma_px, options.motion_smear);
    if (track.empty()) continue;
    depositStar(track, electrons, detector.psf_sigma_px, width, height, signal, touched, touched_list);
    TruthStar& placed = truth.stars.emplace_back(TruthStar{entry.id, entry.vmag, star.pixel.x(), star.pixel.y(),
                                                           star.ideal_pixel.x(), star.ideal_pixel.y(), electrons,
                                                           isOnDetector(camera, star.pixel), std::nullopt,
                                                           std::nullopt});
    if (catalog_pixel) {
      placed.catalog_x_px = catalog_pixel->x();
      placed.catalog_y_px = catalog_pixel->y();
    }
  }
  std::sort(truth.stars.begin(), truth.stars.end(),
            [](const TruthStar& a, const TruthStar& b) { return a.mag < b.mag; });

  clutter::Charge charge{width, height, signal, touched, touched_list};
  if (options.hot_pixels) {
    for (std::size_t index : hotPixelIndices(detector, width, height, options.clutter.hot_pixels)) {
      charge.add(static_cast<int>(index % width), static_cast<int>(index / width), detector.hot_pixel_dark_e_per_s * exposure);
    }
  }
  // Hits and stray light from a stream of their own: a frame's stars and noise are the same with
  // or without them.
  FastRng clutter_rng(frameSeed(seed, -1));
  const double full_scale_e = std::min(detector.full_well_e, (max_adu - detector.bias_adu) * detector.gain_e_per_adu);
  clutter::addCosmicRays(options.clutter.cosmic_rays, full_scale_e, clutter_rng, charge);
  const clutter::StrayLight stray(options.clutter.stray_light_fraction * full_scale_e, width, height, clutter_rng);

  frame.adu.resize(pixel_count);
  auto stray_at = [&](std::size_t i) {
    return stray.none() ? 0.0 : stray.at(static_cast<int>(i % width), static_cast<int>(i / width));
  };
  if (!options.noise) {
    for (std::size_t i = 0; i < pixel_count; ++i) {
      const double charge = std::min(background_e + stray_at(i) + signal[i], detector.full_well_e);
      frame.adu[i] = digitise(charge, detector.gain_e_per_adu, detector.bias_adu, max_adu);
    }
    return frame;
  }
  const BackgroundSampler background(background_e, detector.read_noise_e, detector.gain_e_per_adu,
                                     detector.bias_adu, max_adu);
  // Two 32-bit uniforms per 64-bit draw.
  for (std::size_t i = 0; i < pixel_count; i += 2) {
    const std::uint64_t bits = rng();
    frame.adu[i] = background.sample(static_cast<std::uint32_t>(bits));
    if (i + 1 < pixel_count) frame.adu[i + 1] = background.sample(static_cast<std::uint32_t>(bits >> 32));
  }
  std::normal_distribution<double> unit_normal(0.0, 1.0);
  if (!stray.none()) {
    // Stray light's shot noise on top of the background's, as a Gaussian: its means are tens
    // to thousands of electrons, where Poisson and Gaussian agree.
    for (std::size_t i = 0; i < pixel_count; ++i) {
      const double light = stray_at(i);
      const double extra = std::floor((light + std::sqrt(light) * unit_normal(clutter_rng)) / detector.gain_e_per_adu + 0.5);
      frame.adu[i] = static_cast<std::uint16_t>(std::clamp(frame.adu[i] + extra, 0.0, static_cast<double>(max_adu)));
    }
  }
  // Pixels with star light or hot-pixel charge are simulated in full: Poisson(background) +
  // Poisson(signal) is Poisson(total); charge saturates at the full well before read-out.
  std::normal_distribution<double> read_noise(0.0, 1.0);
  for (std::size_t index : touched_list) {
    std::poisson_distribution<long long> shot(background_e + stray_at(index) + signal[index]);
    const double charge = std::min(static_cast<double>(shot(rng)), detector.full_well_e);
    const double electrons = charge + detector.read_noise_e * read_noise(rng);
    frame.adu[index] = digitise(electrons, detector.gain_e_per_adu, detector.bias_adu, max_adu);
  }
  return frame;
}

Image16 countsFromFrame(const RenderedFrame& frame) { return {frame.width, frame.height, frame.adu}; }

Image imageFromFrame(const RenderedFrame& frame) {
  Image image;
  image.width = frame.width;
  image.height = frame.height;
  image.pixels.assign(frame.adu.begin(), frame.adu.end());
  return image;
}

}  // namespace starcal
