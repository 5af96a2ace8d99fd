// The multiscale search (identify.hpp): one frame's image patterns looked up in every level's
// database at once, each level in its own order, the levels sharing the search by the candidates
// they have looked at.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "starcal/identify.hpp"

#include "pattern_search.hpp"
#include "verify.hpp"

namespace starcal {
namespace {

using pattern_search::Parity;
using pattern_search::SearchBudget;
using pattern_search::SearchSpending;
using verification::Frame;
using verification::SpotGrid;
using verification::Verified;

// One level's share of a frame's search: its settings for the pass, the spots its patterns are
// formed from with their bearings through its camera, and what it has spent in the pass.
struct LevelSearch {
  const FieldLevel& level;
  IdentifyOptions options;
  std::vector<int> pattern_spots;
  std::vector<Eigen::Vector3d> bearings;
  std::vector<std::array<int, 4>> quads;  // 4-sets of the pattern spots, in the order they are tried
  SearchSpending spending;
};

// The order a level tries its image patterns in: brightest first; for a database of each star's
// nearest neighbours, the sets made as it makes its own first (in a sparse or a dense frame, few
// of the brightest spots' other sets are among its patterns).
std::vector<std::array<int, 4>> quadsInTheOrderTried(const FieldLevel& level, const std::vector<Eigen::Vector3d>& bearings) {
  const int neighbours = level.database->options().nearest_neighbours;
  if (neighbours == 0) return pattern_search::brightestFirstQuads(static_cast<int>(bearings.size()));
  return pattern_search::nearestNeighbourQuadsFirst(bearings, neighbours);
}

// The levels a frame can be searched on: a level whose catalog cannot fill its field, or whose
// camera sees fewer than four pattern spots, has nothing to offer and is left out.
std::vector<LevelSearch> levelSearches(const SpotList& spots, const SpotGrid& grid, const std::vector<FieldLevel>& levels) {
  std::vector<LevelSearch> searches;
  for (const FieldLevel& level : levels) {
    if (catalogStarsPerField(*level.catalog, level.nominal, level.database->options().max_magnitude) < kMinCatalogStarsPerField) continue;
    std::vector<int> pattern_spots = verification::patternSpots(spots, level.nominal, level.options);
    if (pattern_spots.size() < 4) continue;
    const Frame frame{spots, grid, *level.catalog, level.nominal, level.options};
    std::vector<Eigen::Vector3d> bearings = pattern_search::patternBearings(pattern_spots, frame);
    std::vector<std::array<int, 4>> quads = quadsInTheOrderTried(level, bearings);
    searches.push_back({level, level.options, std::move(pattern_spots), std::move(bearings), std::move(quads), {}});
  }
  return searches;
}

// A pass over the levels: the focal lengths within `outer` of each level's own, in one parity.
// A second pass does not skip the focal lengths the first took: a hypothesis there may have
// been refused only because its fit left the first pass's window.
struct Pass {
  Parity parity;
  double outer = kLevelScaleWindow;
};

// The passes of a search: each level's own window first, then the focal lengths out to the
// levels beside it (a sparse frame may hold the patterns of the thinner database of the wider
// level only: the known-field path's databases of its tolerance's ends), in the told parity and
// then mirrored, as `parity_search` allows.
std::vector<Pass> passesOf(ParitySearch parity_search) {
  std::vector<Pass> passes;
  for (const Parity parity : {Parity::kTold, Parity::kMirrored}) {
    if (parity == Parity::kTold && parity_search == ParitySearch::kMirroredOnly) continue;
    if (parity == Parity::kMirrored && parity_search == ParitySearch::kToldOnly) continue;
    passes.push_back({parity});
    passes.push_back({parity, kLevelScaleWindowBeside});
  }
  return passes;
}

struct Found {
  const LevelSearch* search;
  Verified verified;
};

// Which image patterns a sweep of the quads looks up, by their largest edge in the level's nominal
// angles. First those the level's database holds at every focal length of the pass (the level's
// reach, levelIdentifyOptions). Then, when none of them was verified, the larger ones it can hold
// only if the frame's field is narrower than the level's: out to the database's largest edge at
// the pass's shortest sky-to-nominal scale. A sparse frame's stored patterns are often its
// largest, since its stars' nearest pattern neighbours lie far apart: of six 1.4 deg frames of 6
// or 7 stars that found none, three held stored patterns only beyond the reach (the others none).
enum class Sweep { kWithinReach, kBeyondReach };

// The largest edge (deg) a sweep looks up on a level in a pass.
double largestEdgeOfSweep(const LevelSearch& search, const Pass& pass, Sweep sweep) {
  const double reach_deg = search.level.options.max_pattern_edge_deg;
  if (sweep == Sweep::kWithinReach) return reach_deg;
  const double held_deg = search.level.database->options().max_edge_deg / (1.0 - pass.outer);
  return std::max(reach_deg, std::floor(held_deg * 1000.0) / 1000.0);
}

// One image pattern of a level looked up in its database and its hypotheses verified; nothing
// when the pattern's edges do not fit the sweep.
std::optional<Found> verifiedFromQuad(const SpotList& spots, const SpotGrid& grid, LevelSearch& search, const std::array<int, 4>& quad,
                                      const Pass& pass, Sweep sweep, std::vector<std::uint32_t>& candidates) {
  const Frame frame{spots, grid, *search.level.catalog, search.level.nominal, search.options};
  const auto image = pattern_search::imagePattern(quad, search.pattern_spots, search.bearings, frame);
  if (!image) return std::nullopt;
  // The second sweep looks up only what the first could not.
  if (sweep == Sweep::kBeyondReach && image->edges[5] <= search.level.options.max_pattern_edge_deg * kDegToRad) return std::nullopt;
  const SearchBudget budget{search.options.max_hypotheses};
  auto verified = pattern_search::verifiedFromPattern(*image, frame, *search.level.database, budget, pass.parity, search.spending,
                                                      candidates);
  if (verified) return Found{&search, std::move(*verified)};
  return std::nullopt;
}

// Each level's quads in its own order until one is verified, the next pattern always the one of
// the level that has looked at the fewest candidates so far: a level whose database offers each
// pattern hundreds (the deep catalog's, for a frame of any field) takes no more of the search than
// one that offers few. The budget of a level is spent across both sweeps of a pass.
std::optional<Found> firstVerifiedInSweep(const SpotList& spots, const SpotGrid& grid, std::vector<LevelSearch>& searches,
                                          const Pass& pass, Sweep sweep) {
  for (auto& search : searches) search.options.max_pattern_edge_deg = largestEdgeOfSweep(search, pass, sweep);
  std::vector<std::uint32_t> candidates;
  std::vector<std::size_t> next(searches.size(), 0);
  for (;;) {
    std::optional<std::size_t> chosen;
    for (std::size_t i = 0; i < searches.size(); ++i) {
      if (searches[i].spending.exhausted || next[i] >= searches[i].quads.size()) continue;
      if (!chosen || searches[i].spending.lookups < searches[*chosen].spending.lookups) chosen = i;
    }
    if (!chosen) return std::nullopt;
    LevelSearch& search = searches[*chosen];
    if (auto found = verifiedFromQuad(spots, grid, search, search.quads[next[*chosen]++], pass, sweep, candidates)) return found;
  }
}

// A pass: the patterns within each level's reach, then those beyond it.
std::optional<Found> firstVerifiedOnAnyLevel(const SpotList& spots, const SpotGrid& grid, std::vector<LevelSearch>& searches,
                                             const Pass& pass, bool& budget_spent) {
  for (auto& search : searches) {
    search.spending = {};
    search.options.max_focal_scale_error = pass.outer;
  }
  for (const Sweep sweep : {Sweep::kWithinReach, Sweep::kBeyondReach}) {
    if (auto found = firstVerifiedInSweep(spots, grid, searches, pass, sweep)) return found;
  }
  budget_spent = std::all_of(searches.begin(), searches.end(), [](const LevelSearch& s) { return s.spending.exhausted; });
  return std::nullopt;
}

std::string levelsDescription(const std::vector<FieldLevel>& levels) {
  const double widest = fieldOfView(levels.front().nominal).width_deg, narrowest = fieldOfView(levels.back().nominal).width_deg;
  char text[160];
  std::snprintf(text, sizeof text,
                "%zu database levels of %.3g to %.3g deg across the width, focal length within +-%.1f %% of each, then +-%.0f %%",
                levels.size(), widest, narrowest, 100.0 * kLevelScaleWindow, 100.0 * kLevelScaleWindowBeside);
  return text;
}

}  // namespace

IdentifyOptions levelIdentifyOptions(const CameraModel& level_nominal, const StarCatalog& catalog) {
  IdentifyOptions options = identifyOptionsFor(level_nominal, catalog, kLevelScaleWindow);
  // The level's database holds patterns to kDatabasePatternEdgeOfField of its field (on the 2 %
  // grid, up to 1 % narrower); a frame of the window's widest field shows them that much larger.
  // Larger image patterns, which it holds only for narrower frames, are looked up after these
  // (Sweep::kBeyondReach), so that a dense frame does not spend its budget on them first.
  const double reach_deg = kDatabasePatternEdgeOfField * 0.99 / (1.0 + kLevelScaleWindow) * patternFieldDeg(level_nominal);
  options.max_pattern_edge_deg = std::min(options.max_pattern_edge_deg, std::floor(reach_deg * 1000.0) / 1000.0);
  options.explain_beyond_tolerance = false;  // another level takes the focal lengths beyond the window
  return options;
}

std::vector<int> databaseLevelsBetween(double shortest_focal_widths, double longest_focal_widths) {
  // Each focal length has one nearest level; the windows overlap the neighbours' by 1 %, so the
  // nearest levels of the range's ends and those between take every focal length of it. The
  // narrowest level's window reaches the narrowest field identified, and no field beyond it.
  const int first = nearestDatabaseLevel(shortest_focal_widths);
  const int last = nearestDatabaseLevel(longest_focal_widths);
  std::vector<int> levels;
  for (int level = first; level <= last; ++level) levels.push_back(level);
  return levels;
}

Identification identifyAcrossLevels(const SpotList& spots, const std::vector<FieldLevel>& levels, ParitySearch parity_search) {
  if (levels.empty()) throw std::invalid_argument("identifyAcrossLevels: no level to search");
  const auto start_time = std::chrono::steady_clock::now();
  const SpotGrid grid(spots, 32);
  std::vector<LevelSearch> searches = levelSearches(spots, grid, levels);
  Identification id;
  bool budget_spent = false;
  const std::vector<Pass> passes = passesOf(parity_search);
  for (std::size_t p = 0; p < passes.size(); ++p) {
    const Pass& pass = passes[p];
    bool spent = false;
    if (auto found = firstVerifiedOnAnyLevel(spots, grid, searches, pass, spent)) {
      const LevelSearch& search = *found->search;
      const Frame frame{spots, grid, *search.level.catalog, search.level.nominal, search.options};
      verification::recordSolution(id, found->verified, frame);
      verification::recordFrame(id, spots, search.level.nominal, *search.level.catalog, start_time);
      return id;
    }
    // The first pass's outcome is the one a user can act on.
    if (p == 0) budget_spent = spent;
  }
  if (searches.empty()) {
    id.reason = "too few point-like spots (" + std::to_string(spots.spots.size()) + " spots) to form a 4-star pattern, or no " +
                "field of the range that the catalogs can fill";
    id.failure = IdentifyFailure::kTooFewSpots;
  } else if (budget_spent) {
    id.reason = "no pattern hypothesis verified within each level's " + std::to_string(levels.front().options.max_hypotheses) +
                " tries (" + levelsDescription(levels) + ")";
    id.failure = IdentifyFailure::kBudgetSpent;
  } else {
    id.reason = "no 4-star pattern of the brightest spots matched the catalog at any field (" + levelsDescription(levels) + ")";
    id.failure = IdentifyFailure::kNoPatternMatched;
  }
  verification::recordFrame(id, spots, levels.front().nominal, *levels.front().catalog, start_time);
  return id;
}

}  // namespace starcal
