#pragma once
// How the calibration shares its passes over the frames between threads, and how it finds exact
// medians of hundreds of millions of pair values without keeping them: internal to calibrate.
#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <vector>

#include "starcal/parallel.hpp"

namespace starcal::frame_passes {

// The frames are worked through in fixed chunks of consecutive frames, the unit of work the
// threads share. Chunks are fixed by frame index, not by thread, and combined in order, so no
// result depends on the number of threads.
constexpr std::size_t kFramesPerChunk = 8;

struct FrameRange {
  std::size_t first, last;
};


template <class Part, class Work>
std::vector<Part> overChunks(std::size_t frame_count, const Work& work) {
  std::vector<Part> parts((frame_count + kFramesPerChunk - 1) / kFramesPerChunk);
  parallelFor(static_cast<int>(parts.size()), defaultThreadCount(), [&](int c) {
    const std::size_t first = static_cast<std::size_t>(c) * kFramesPerChunk;
    parts[c] = work(FrameRange{first, std::min(frame_count, first + kFramesPerChunk)});
  });
  return parts;
}

// Counts of non-negative doubles by their top 12 bits (sign and exponent): one bin per octave.
// Non-negative doubles order as their bit patterns do, which is what the selection below uses.
struct OctaveHistogram {
  std::vector<std::uint64_t> counts = std::vector<std::uint64_t>(1 << 12, 0);
  void add(double value) { ++counts[std::bit_cast<std::uint64_t>(value) >> 52]; }
  void add(const OctaveHistogram& other) {
    for (std::size_t b = 0; b < counts.size(); ++b) counts[b] += other.counts[b];
  }
};

// The frames split into one range per thread: for work whose result does not depend on order.
template <class Part, class Work>
std::vector<Part> overThreadRanges(std::size_t frame_count, const Work& work) {
  const std::size_t ranges = static_cast<std::size_t>(defaultThreadCount());
  std::vector<Part> parts(ranges);
  parallelFor(static_cast<int>(ranges), static_cast<int>(ranges), [&](int t) {
    parts[t] = work(FrameRange{frame_count * t / ranges, frame_count * (t + 1) / ranges});
  });
  return parts;
}

// The k-th smallest (from 0) of the non-negative values that each_value(range, take) hands to
// take(value), range by range (ranges of frames, or of anything else counted by frame_count),
// given their octave histogram when the caller has it: an exact selection in a few passes over
// the values instead of a copy of them all. The bits are found 13 at a time from histograms;
// once at most collect_at_most candidates are left they are collected and the k-th of them
// picked. Where a pass is expensive (values computed again) that is many; where it is cheap
// (values kept in memory) a few, since selecting among many costs more than another pass.
template <class EachValue>
double kthSmallest(std::size_t frame_count, std::size_t k, const EachValue& each_value, const OctaveHistogram* octaves = nullptr,
                   std::size_t collect_at_most = std::size_t{1} << 18) {
  constexpr int kDigitBits = 13;
  std::vector<std::uint64_t> counts;
  if (octaves) {
    counts = octaves->counts;
  } else {
    OctaveHistogram all;
    for (const auto& part : overThreadRanges<OctaveHistogram>(frame_count, [&](FrameRange range) {
           OctaveHistogram histogram;
           each_value(range, [&](double value) { histogram.add(value); });
           return histogram;
         })) {
      all.add(part);
    }
    counts = std::move(all.counts);
  }
  std::uint64_t prefix = 0;
  int known_bits = 0, digit_bits = 12;
  for (;;) {
    std::size_t bin = 0;
    while (k >= counts[bin]) k -= counts[bin++];
    prefix = (prefix << digit_bits) | bin;
    known_bits += digit_bits;
    if (known_bits == 64) return std::bit_cast<double>(prefix);
    const int known = known_bits;
    auto matches = [&](double value) { return (std::bit_cast<std::uint64_t>(value) >> (64 - known)) == prefix; };
    if (counts[bin] <= collect_at_most) {
      using Values = std::vector<double>;
      Values candidates;
      for (auto& part : overThreadRanges<Values>(frame_count, [&](FrameRange range) {
             Values values;
             each_value(range, [&](double value) {
               if (matches(value)) values.push_back(value);
             });
             return values;
           })) {
        candidates.insert(candidates.end(), part.begin(), part.end());
      }
      std::nth_element(candidates.begin(), candidates.begin() + static_cast<std::ptrdiff_t>(k), candidates.end());
      return candidates[k];
    }
    digit_bits = std::min(kDigitBits, 64 - known_bits);
    const int shift = 64 - known_bits - digit_bits;
    const std::uint64_t mask = (std::uint64_t{1} << digit_bits) - 1;
    using Counts = std::vector<std::uint64_t>;
    counts.assign(std::size_t{1} << digit_bits, 0);
    for (const auto& part : overThreadRanges<Counts>(frame_count, [&](FrameRange range) {
           Counts histogram(std::size_t{1} << digit_bits, 0);
           each_value(range, [&](double value) {
             if (matches(value)) ++histogram[(std::bit_cast<std::uint64_t>(value) >> shift) & mask];
           });
           return histogram;
         })) {
      for (std::size_t b = 0; b < counts.size(); ++b) counts[b] += part[b];
    }
  }
}

// Where the median |residual| is expected (near the last one, since a step moves it little) and
// how wide a window around it to keep, so that about 65 000 values fall into it whatever the
// number of pairs: with the median inside, the selection needs no further pass.
struct MedianWindow {
  // As bit patterns (non-negative doubles order as these do); a single value unless a median is
  // expected.
  std::uint64_t low = 1, span = 0;
  static MedianWindow around(double expected_median, std::size_t pairs) {
    if (!(expected_median > 0.0)) return {};
    const double relative = std::clamp(65536.0 / (0.86 * static_cast<double>(pairs)), 1e-6, 0.05);
    const auto low = std::bit_cast<std::uint64_t>(expected_median * (1.0 - relative));
    return {low, std::bit_cast<std::uint64_t>(expected_median * (1.0 + relative)) - low};
  }
  // One unsigned comparison each, so that callers need no branch on where a value falls: near
  // the median that is a coin toss, which a branch would mispredict half the time.
  bool isBelow(double value) const { return std::bit_cast<std::uint64_t>(value) < low; }
  bool isInside(double value) const { return std::bit_cast<std::uint64_t>(value) - low <= span; }  // below wraps
};

// The k-th smallest (from 0) of values kept in parts (one vector per chunk of frames). First
// from a window around the k-th of an evenly spaced sample of a few thousand values: one pass
// counts the values below the window and collects those inside, and when the k-th is among
// them it is picked there. A window that misses it (values ordered in some unlucky way) costs
// one pass more, before the histogram selection; the answer is exact either way.
inline double kthSmallestKept(const std::vector<std::vector<double>>& parts, std::size_t k, const OctaveHistogram* octaves = nullptr) {
  std::size_t total = 0;
  for (const auto& part : parts) total += part.size();
  const std::size_t stride = std::max<std::size_t>(1, total / 4096);
  std::vector<double> sample;
  std::size_t start = 0;  // index of the part's first value among all
  for (const auto& part : parts) {
    for (std::size_t i = (start + stride - 1) / stride * stride - start; i < part.size(); i += stride) sample.push_back(part[i]);
    start += part.size();
  }
  // The k-th value's rank in the sample, give or take four binomial sigmas and two values.
  const double m = static_cast<double>(sample.size()), q = (static_cast<double>(k) + 0.5) / static_cast<double>(total);
  const double margin = 4.0 * std::sqrt(q * (1.0 - q) * m) + 2.0;
  const auto low_rank = static_cast<std::size_t>(std::max(0.0, std::floor(q * m - margin)));
  const auto high_rank = static_cast<std::size_t>(std::min(m - 1.0, std::ceil(q * m + margin)));
  std::nth_element(sample.begin(), sample.begin() + static_cast<std::ptrdiff_t>(low_rank), sample.end());
  const double low = sample[low_rank];
  std::nth_element(sample.begin() + static_cast<std::ptrdiff_t>(low_rank), sample.begin() + static_cast<std::ptrdiff_t>(high_rank), sample.end());
  const double high = sample[high_rank];
  std::size_t below = 0;
  std::vector<double> inside;
  for (const auto& part : parts) {
    const std::size_t first = inside.size();
    inside.resize(first + part.size());
    std::size_t kept = first;
    for (double value : part) {
      below += static_cast<std::size_t>(value < low);
      inside[kept] = value;
      kept += static_cast<std::size_t>(value >= low && value <= high);
    }
    inside.resize(kept);
  }
  if (k >= below && k - below < inside.size()) {
    const auto kth = inside.begin() + static_cast<std::ptrdiff_t>(k - below);
    std::nth_element(inside.begin(), kth, inside.end());
    return *kth;
  }
  constexpr std::size_t kCollectAtMost = 4096;
  return kthSmallest(parts.size(), k, [&](FrameRange range, const auto& take) {
    for (std::size_t p = range.first; p < range.last; ++p) {
      for (double value : parts[p]) take(value);
    }
  }, octaves, kCollectAtMost);
}

}  // namespace starcal::frame_passes
