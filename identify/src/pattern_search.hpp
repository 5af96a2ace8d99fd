#pragma once
// The pattern search's steps, shared by the search of one camera (identify.cpp) and the search
// over many fields at once (multiscale.cpp): image patterns of the brightest spots, their
// candidates in a database, each candidate a hypothesis verified in full. Internal to the
// identify library.
#include <array>
#include <optional>
#include <vector>

#include "starcal/identify.hpp"

#include "verify.hpp"

namespace starcal::pattern_search {

using verification::Frame;
using verification::Verified;

// The four spots of an image pattern, their nominal-camera bearings and sorted edges.
struct ImagePattern {
  std::array<int, 4> spots;
  std::array<Eigen::Vector3d, 4> bearings;
  std::array<double, 6> edges;
  Eigen::Vector2d centre;
  double radius_px = 0.0;  // from the centre to the farthest of its spots
};

// Which camera a search tries: the one it was told, or (once that found nothing) its mirror image.
enum class Parity { kTold, kMirrored };

// How far a pattern search may go, and which focal scales it leaves out (those an earlier search
// of the same frame tried already).
struct SearchBudget {
  int max_hypotheses = 0;
  double skip_scales_within = -1.0;  // |scale - 1| at or below this: not tried again
};

// What a search has spent: hypotheses verified in full (the expensive step) and candidate
// patterns looked at (at most 50 per hypothesis of the budget).
struct SearchSpending {
  int hypotheses = 0;
  long lookups = 0;
  bool exhausted = false;
};

// The 4-sets of the first `count` spots, brightest first: all sets of the first k spots before
// any set that needs spot k+1.
std::vector<std::array<int, 4>> brightestFirstQuads(int count);
// The same 4-sets in the order a database of nearest-neighbour patterns most likely holds them:
// first each spot, brightest first, with three of its `neighbours` nearest spots (by their
// bearings), as such a database makes its patterns of its stars, then every other set brightest
// first. Each set once, its spots ascending.
std::vector<std::array<int, 4>> nearestNeighbourQuadsFirst(const std::vector<Eigen::Vector3d>& bearings, int neighbours);

// The nominal camera's bearings of the pattern spots.
std::vector<Eigen::Vector3d> patternBearings(const std::vector<int>& pattern_spots, const Frame& frame);

// The pattern of four pattern spots (indices into `pattern_spots`), when its edges fit the
// frame's limits.
std::optional<ImagePattern> imagePattern(const std::array<int, 4>& quad, const std::vector<int>& pattern_spots,
                                         const std::vector<Eigen::Vector3d>& bearings, const Frame& frame);

// A database of nearest-neighbour patterns (the deep catalog's, millions of them) offers an image
// pattern many candidates of its shape within the tolerances, and the right one, when there,
// fits it best: of 598 frames rendered at 1.4 and 4 deg and identified, its verified hypothesis
// was the best-fitting of its pattern's in 597 and the second in one. Such a pattern's hypotheses
// are verified best-fitting first, at most this many, so that the budget reaches more of the
// frame's patterns.
inline constexpr std::size_t kVerifiedPerDeepImagePattern = 3;
// The candidates of one image pattern in `database`, each a hypothesis verified in full, until
// one holds: the accepted fit, or nothing. `spending` counts what was tried and is marked
// exhausted when the budget ran out; `candidates` is scratch space.
std::optional<Verified> verifiedFromPattern(const ImagePattern& image, const Frame& frame, const PatternDatabase& database,
                                            const SearchBudget& budget, Parity parity, SearchSpending& spending,
                                            std::vector<std::uint32_t>& candidates);

}  // namespace starcal::pattern_search
