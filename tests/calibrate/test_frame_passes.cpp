// The calibration's exact selection of medians among millions of pair values (internal to the
// calibrate library, tested here because every robust scale and outlier depends on it).
#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include "../../calibrate/src/frame_passes.hpp"

namespace starcal::frame_passes {
namespace {

double kthByNthElement(const std::vector<std::vector<double>>& parts, std::size_t k) {
  std::vector<double> all;
  for (const auto& part : parts) all.insert(all.end(), part.begin(), part.end());
  std::nth_element(all.begin(), all.begin() + static_cast<std::ptrdiff_t>(k), all.end());
  return all[k];
}

std::vector<std::vector<double>> inParts(const std::vector<double>& values, std::size_t part_size) {
  std::vector<std::vector<double>> parts;
  for (std::size_t i = 0; i < values.size(); i += part_size) {
    parts.emplace_back(values.begin() + static_cast<std::ptrdiff_t>(i),
                       values.begin() + static_cast<std::ptrdiff_t>(std::min(values.size(), i + part_size)));
  }
  return parts;
}

TEST(Selection, KeptValuesGiveTheExactKthSmallestWithTiesAndSkewedValues) {
  std::mt19937_64 rng(3);
  std::lognormal_distribution<double> skewed(0.0, 2.0);
  std::vector<double> values(300000);
  for (double& v : values) v = skewed(rng);
  for (std::size_t i = 0; i < values.size(); i += 7) values[i] = values[i / 2];  // ties
  const auto parts = inParts(values, 23456);
  for (std::size_t k : {std::size_t{0}, std::size_t{1}, values.size() / 3, values.size() / 2, values.size() - 1}) {
    EXPECT_EQ(kthSmallestKept(parts, k), kthByNthElement(parts, k)) << "k = " << k;
  }
}

// Values laid out so that the evenly spaced sample sees only the largest: its window misses the
// median, and the histogram selection must still find it exactly.
TEST(Selection, AnUnluckySampleFallsBackAndStaysExact) {
  const std::size_t count = 400000, stride = count / 4096;
  std::vector<double> values(count);
  for (std::size_t i = 0; i < count; ++i) values[i] = i % stride == 0 ? 1e6 + static_cast<double>(i) : 1e-3 * static_cast<double>(i);
  const auto parts = inParts(values, count);  // one part, so the sample positions are the multiples of stride
  EXPECT_EQ(kthSmallestKept(parts, count / 2), kthByNthElement(parts, count / 2));
  const std::size_t last_sampled = (count - 1) / stride * stride;
  EXPECT_EQ(kthSmallestKept(parts, count - 1), 1e6 + static_cast<double>(last_sampled));
}

TEST(Selection, PassesOverValuesGiveTheSameKthAsKeepingThem) {
  std::mt19937_64 rng(4);
  std::exponential_distribution<double> spread(1.0);
  std::vector<double> values(200000);
  for (double& v : values) v = spread(rng);
  const auto parts = inParts(values, 10000);
  const std::size_t k = values.size() / 2;
  const double by_passes = kthSmallest(parts.size(), k, [&](FrameRange range, const auto& take) {
    for (std::size_t p = range.first; p < range.last; ++p) {
      for (double v : parts[p]) take(v);
    }
  });
  EXPECT_EQ(by_passes, kthByNthElement(parts, k));
  EXPECT_EQ(kthSmallestKept(parts, k), by_passes);
}

}  // namespace
}  // namespace starcal::frame_passes
