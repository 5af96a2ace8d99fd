#include <algorithm>
#include <cmath>

#include "starcal/identify.hpp"

namespace starcal {
namespace {

double angleBetween(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

// Stars that may take part in patterns: the brightest, thinned so that dense regions do not
// drown the database (at most `count` stars within `radius` of each kept star).
std::vector<int> patternStars(const StarCatalog& catalog, const PatternDatabaseOptions& options) {
  std::vector<int> order;
  for (int i = 0; i < static_cast<int>(catalog.stars().size()); ++i) {
    if (catalog.stars()[i].vmag <= options.max_magnitude) order.push_back(i);
  }
  std::sort(order.begin(), order.end(),
            [&](int a, int b) { return catalog.stars()[a].vmag < catalog.stars()[b].vmag; });
  std::vector<int> kept;
  std::vector<std::uint8_t> is_kept(catalog.stars().size(), 0);
  const double radius = options.density_radius_deg * kDegToRad;
  for (int index : order) {
    int nearby = 0;
    for (int other : catalog.queryCone(catalog.stars()[index].unit, radius, options.max_magnitude)) {
      nearby += is_kept[other];
    }
    if (nearby < options.density_count) {
      kept.push_back(index);
      is_kept[index] = 1;
    }
  }
  return kept;
}

}  // namespace

std::array<double, 6> sortedEdges(const std::array<Eigen::Vector3d, 4>& v) {
  std::array<double, 6> edges = {angleBetween(v[0], v[1]), angleBetween(v[0], v[2]), angleBetween(v[0], v[3]),
                                 angleBetween(v[1], v[2]), angleBetween(v[1], v[3]), angleBetween(v[2], v[3])};
  std::sort(edges.begin(), edges.end());
  return edges;
}

PatternDatabase PatternDatabase::build(const StarCatalog& catalog, const PatternDatabaseOptions& options) {
  PatternDatabase db;
  db.options_ = options;
  db.bin_width_ = 2.0 * options.ratio_tolerance;
  const std::vector<int> stars = patternStars(catalog, options);
  std::vector<std::uint8_t> is_pattern_star(catalog.stars().size(), 0);
  for (int s : stars) is_pattern_star[s] = 1;
  const double max_edge = options.max_edge_deg * kDegToRad;
  const double min_dot = std::cos(max_edge);
  const auto& all = catalog.stars();
  // Each 4-set is generated once, from its lowest catalog index.
  for (int a : stars) {
    std::vector<int> near;
    for (int b : catalog.queryCone(all[a].unit, max_edge, options.max_magnitude)) {
      if (b > a && is_pattern_star[b]) near.push_back(b);
    }
    std::sort(near.begin(), near.end());
    const int n = static_cast<int>(near.size());
    for (int i = 0; i < n; ++i) {
      for (int j = i + 1; j < n; ++j) {
        if (all[near[i]].unit.dot(all[near[j]].unit) < min_dot) continue;
        for (int k = j + 1; k < n; ++k) {
          if (all[near[i]].unit.dot(all[near[k]].unit) < min_dot) continue;
          if (all[near[j]].unit.dot(all[near[k]].unit) < min_dot) continue;
          const std::array<Eigen::Vector3d, 4> v = {all[a].unit, all[near[i]].unit, all[near[j]].unit, all[near[k]].unit};
          const auto edges = sortedEdges(v);
          if (edges[0] < 0.2 * kDegToRad) continue;  // near-coincident stars: unstable ratios
          std::array<float, 5> ratios;
          std::array<int, 5> bins;
          for (int r = 0; r < 5; ++r) {
            ratios[r] = static_cast<float>(edges[r] / edges[5]);
            bins[r] = static_cast<int>(ratios[r] / db.bin_width_);
          }
          const auto index = static_cast<std::uint32_t>(db.patterns_.size());
          db.patterns_.push_back({{static_cast<std::uint16_t>(a), static_cast<std::uint16_t>(near[i]),
                                   static_cast<std::uint16_t>(near[j]), static_cast<std::uint16_t>(near[k])}});
          db.ratios_.push_back(ratios);
          db.index_.push_back({db.keyOf(bins), index});
        }
      }
    }
  }
  std::sort(db.index_.begin(), db.index_.end());
  return db;
}

std::uint64_t PatternDatabase::keyOf(const std::array<int, 5>& bins) const {
  std::uint64_t key = 0;
  for (int b : bins) key = key * 64 + static_cast<std::uint64_t>(std::clamp(b, 0, 63));
  return key;
}

void PatternDatabase::lookup(const std::array<double, 5>& ratios, std::vector<std::uint32_t>& out) const {
  out.clear();
  const double tolerance = options_.ratio_tolerance;
  std::array<int, 5> low, high;
  for (int r = 0; r < 5; ++r) {
    low[r] = static_cast<int>(std::max(0.0, ratios[r] - tolerance) / bin_width_);
    high[r] = static_cast<int>(std::max(0.0, ratios[r] + tolerance) / bin_width_);
  }
  std::array<int, 5> bins = low;
  while (true) {
    const std::uint64_t key = keyOf(bins);
    auto range = std::equal_range(index_.begin(), index_.end(), std::make_pair(key, std::uint32_t{0}),
                                  [](const auto& a, const auto& b) { return a.first < b.first; });
    for (auto it = range.first; it != range.second; ++it) {
      const auto& candidate = ratios_[it->second];
      bool close = true;
      for (int r = 0; r < 5 && close; ++r) close = std::abs(candidate[r] - ratios[r]) <= tolerance;
      if (close) out.push_back(it->second);
    }
    int r = 0;
    while (r < 5 && bins[r] == high[r]) {
      bins[r] = low[r];
      ++r;
    }
    if (r == 5) break;
    ++bins[r];
  }
}

std::size_t PatternDatabase::memoryBytes() const {
  return patterns_.capacity() * sizeof(Pattern) + ratios_.capacity() * sizeof(ratios_[0]) +
         index_.capacity() * sizeof(index_[0]);
}

}  // namespace starcal
