// The pattern search's steps (pattern_search.hpp): image patterns of a frame's pattern spots in
// the orders they are tried, their candidates in a database made hypotheses, each verified.
#include <algorithm>
#include <cmath>
#include <cstdlib>

#include "pattern_search.hpp"

namespace starcal {
namespace {

using verification::angleBetween;
using verification::Frame;
using verification::grownOutwards;
using verification::Model;
using verification::verify;
using verification::Verified;
using pattern_search::ImagePattern;
using pattern_search::Parity;
using pattern_search::SearchSpending;

// The sign of the volume the four directions span: a rotation keeps it, a mirror turns it over.
bool handedness(const std::array<Eigen::Vector3d, 4>& v) {
  return (v[0] - v[3]).dot((v[1] - v[3]).cross(v[2] - v[3])) > 0.0;
}
bool handedness(const CameraModel& camera, const ImagePattern& image, const Frame& frame) {
  std::array<Eigen::Vector3d, 4> v;
  for (int i = 0; i < 4; ++i) {
    const Spot& spot = frame.spots.spots[image.spots[i]];
    v[i] = bearingFromPixel(camera, {spot.x_px, spot.y_px});
  }
  return handedness(v);
}

// The attitude that rotates the pattern's stars onto the spots' directions through model.camera
// (Wahba), into model.rotation; the farthest any star then lands from its spot (rad), when every
// one lands within the allowance.
std::optional<double> rotatesOntoTheSky(const ImagePattern& image, const std::array<Eigen::Vector3d, 4>& inertial,
                                        double largest_edge, const Frame& frame, Model& model) {
  std::vector<Eigen::Vector3d> camera_vectors, inertial_vectors(inertial.begin(), inertial.end());
  for (int i = 0; i < 4; ++i) {
    const Spot& spot = frame.spots.spots[image.spots[i]];
    camera_vectors.push_back(bearingFromPixel(model.camera, {spot.x_px, spot.y_px}));
  }
  model.rotation = solveWahba(camera_vectors, inertial_vectors);
  // Small patterns get a proportionally small allowance, so a mirror image cannot slip through.
  const double allowance = std::min(0.5 * kDegToRad, 0.04 * largest_edge);
  double misfit = 0.0;
  for (int i = 0; i < 4; ++i) {
    misfit = std::max(misfit, angleBetween(model.rotation * inertial_vectors[i], camera_vectors[i]));
    if (misfit > allowance) return std::nullopt;
  }
  return misfit;
}

// A hypothesis and how closely its pattern fits the image's (rotatesOntoTheSky's misfit).
struct Hypothesis {
  Model model;
  double misfit = 0.0;
};

// A hypothesis from an image pattern and a catalog pattern: the focal length from the ratio of
// their sizes, the star correspondence from the best permutation, the attitude from Wahba.
// Empty when the scale is outside the tolerance or the pattern cannot be rotated onto the sky
// in either parity (a different shape).
std::optional<Hypothesis> hypothesisFrom(const ImagePattern& image, const PatternDatabase::Pattern& pattern, const Frame& frame,
                                    Parity parity) {
  const auto& stars = frame.catalog.stars();
  const std::array<Eigen::Vector3d, 4> w = {stars[pattern.stars[0]].unit, stars[pattern.stars[1]].unit,
                                            stars[pattern.stars[2]].unit, stars[pattern.stars[3]].unit};
  const auto sky_edges = sortedEdges(w);
  double num = 0, den = 0;
  for (int e = 0; e < 6; ++e) {
    num += sky_edges[e] * image.edges[e];
    den += image.edges[e] * image.edges[e];
  }
  const double scale = num / den;  // sky angle / nominal angle ~ f_nominal / f_true
  if (std::abs(scale - 1.0) > frame.options.max_focal_scale_error) return std::nullopt;
  // The angles between the stars and between the spots, once: the 24 orderings below compare
  // them 144 times.
  std::array<std::array<double, 4>, 4> sky_angle{}, image_angle{};
  for (int i = 0; i < 4; ++i) {
    for (int j = i + 1; j < 4; ++j) {
      sky_angle[i][j] = sky_angle[j][i] = angleBetween(w[i], w[j]);
      image_angle[i][j] = angleBetween(image.bearings[i], image.bearings[j]);
    }
  }
  std::array<int, 4> perm = {0, 1, 2, 3}, best_perm = perm;
  double best_cost = 1e30;
  do {
    double cost = 0;
    for (int i = 0; i < 4; ++i) {
      for (int j = i + 1; j < 4; ++j) {
        const double diff = image_angle[i][j] * scale - sky_angle[perm[i]][perm[j]];
        cost += diff * diff;
      }
    }
    if (cost < best_cost) {
      best_cost = cost;
      best_perm = perm;
    }
  } while (std::next_permutation(perm.begin(), perm.end()));
  Model model;
  model.camera = frame.nominal;
  model.camera.focal_mm = frame.nominal.focal_mm / scale;
  std::array<Eigen::Vector3d, 4> inertial_vectors;
  for (int i = 0; i < 4; ++i) inertial_vectors[i] = w[best_perm[i]];
  if (parity == Parity::kTold) {
    if (const auto misfit = rotatesOntoTheSky(image, inertial_vectors, sky_edges[5], frame, model)) return Hypothesis{model, *misfit};
    return std::nullopt;
  }
  // Edge ratios are the same in a mirror image: a pattern whose handedness is the sky's opposite
  // is tried through the camera of the other parity, and verified as any other hypothesis.
  if (handedness(model.camera, image, frame) == handedness(inertial_vectors)) return std::nullopt;
  model.camera.parity = -model.camera.parity;
  if (const auto misfit = rotatesOntoTheSky(image, inertial_vectors, sky_edges[5], frame, model)) return Hypothesis{model, *misfit};
  return std::nullopt;
}

}  // namespace

namespace pattern_search {

// The 4-sets of the first `count` spots, brightest first: all sets of the first k spots before
// any set that needs spot k+1.
std::vector<std::array<int, 4>> brightestFirstQuads(int count) {
  std::vector<std::array<int, 4>> quads;
  for (int d = 3; d < count; ++d) {
    for (int c = 2; c < d; ++c) {
      for (int b = 1; b < c; ++b) {
        for (int a = 0; a < b; ++a) quads.push_back({a, b, c, d});
      }
    }
  }
  return quads;
}

std::vector<std::array<int, 4>> nearestNeighbourQuadsFirst(const std::vector<Eigen::Vector3d>& bearings, int neighbours) {
  const int count = static_cast<int>(bearings.size());
  std::vector<std::array<int, 4>> quads;
  std::vector<char> taken(static_cast<std::size_t>(count) * count * count * count, 0);
  const auto add = [&](std::array<int, 4> quad) {
    std::sort(quad.begin(), quad.end());
    char& seen = taken[static_cast<std::size_t>(((quad[0] * count + quad[1]) * count + quad[2]) * count + quad[3])];
    if (seen) return;
    seen = 1;
    quads.push_back(quad);
  };
  std::vector<std::pair<double, int>> nearest;
  for (int a = 0; a < count; ++a) {
    nearest.clear();
    for (int b = 0; b < count; ++b) {
      if (b != a) nearest.push_back({-bearings[a].dot(bearings[b]), b});
    }
    const auto n = static_cast<std::ptrdiff_t>(std::min<std::size_t>(nearest.size(), static_cast<std::size_t>(neighbours)));
    std::partial_sort(nearest.begin(), nearest.begin() + n, nearest.end());
    for (std::ptrdiff_t i = 0; i < n; ++i) {
      for (std::ptrdiff_t j = i + 1; j < n; ++j) {
        for (std::ptrdiff_t k = j + 1; k < n; ++k) add({a, nearest[i].second, nearest[j].second, nearest[k].second});
      }
    }
  }
  for (const auto& quad : brightestFirstQuads(count)) add(quad);
  return quads;
}

// The pattern of four pattern spots (indices into `pattern_spots`), when its edges fit the
// database's limits.
std::optional<ImagePattern> imagePattern(const std::array<int, 4>& quad, const std::vector<int>& pattern_spots,
                                         const std::vector<Eigen::Vector3d>& bearings, const Frame& frame) {
  ImagePattern image{{pattern_spots[quad[0]], pattern_spots[quad[1]], pattern_spots[quad[2]], pattern_spots[quad[3]]},
                     {bearings[quad[0]], bearings[quad[1]], bearings[quad[2]], bearings[quad[3]]},
                     {},
                     {}};
  image.edges = sortedEdges(image.bearings);
  if (image.edges[5] > frame.options.max_pattern_edge_deg * kDegToRad ||
      image.edges[0] < frame.options.min_pattern_edge_deg * kDegToRad) {
    return std::nullopt;
  }
  image.centre = Eigen::Vector2d::Zero();
  for (int s : image.spots) image.centre += Eigen::Vector2d(frame.spots.spots[s].x_px, frame.spots.spots[s].y_px) / 4.0;
  image.radius_px = 0.0;
  for (int s : image.spots) {
    image.radius_px = std::max(image.radius_px, (Eigen::Vector2d(frame.spots.spots[s].x_px, frame.spots.spots[s].y_px) - image.centre).norm());
  }
  return image;
}

std::vector<Eigen::Vector3d> patternBearings(const std::vector<int>& pattern_spots, const Frame& frame) {
  std::vector<Eigen::Vector3d> bearings;
  for (int index : pattern_spots) {
    const Spot& spot = frame.spots.spots[index];
    bearings.push_back(bearingFromPixel(frame.nominal, {spot.x_px, spot.y_px}));
  }
  return bearings;
}

namespace {

// A hypothesis verified in full (the expensive step the budget counts), and grown outwards.
std::optional<Verified> verifiedHypothesis(const Model& model, const ImagePattern& image, const Frame& frame,
                                           SearchSpending& spending) {
  ++spending.hypotheses;
  Verified verified = verify(model, image.centre, image.radius_px, frame);
  if (!verified.ok) return std::nullopt;
  Verified grown = grownOutwards(verified, image.centre, frame);
  if (grown.ok) return grown;
  return std::nullopt;
}

}  // namespace

std::optional<Verified> verifiedFromPattern(const ImagePattern& image, const Frame& frame, const PatternDatabase& database,
                                            const SearchBudget& budget, Parity parity, SearchSpending& spending,
                                            std::vector<std::uint32_t>& candidates) {
  std::array<double, 5> ratios;
  for (int r = 0; r < 5; ++r) ratios[r] = image.edges[r] / image.edges[5];
  database.lookup(ratios, candidates);
  const bool best_first = database.options().nearest_neighbours > 0;
  std::vector<Hypothesis> hypotheses;
  for (std::uint32_t candidate : candidates) {
    if (spending.hypotheses >= budget.max_hypotheses || ++spending.lookups > 50L * budget.max_hypotheses) {
      spending.exhausted = true;
      break;
    }
    auto hypothesis = hypothesisFrom(image, database.pattern(candidate), frame, parity);
    if (!hypothesis) continue;
    if (std::abs(frame.nominal.focal_mm / hypothesis->model.camera.focal_mm - 1.0) <= budget.skip_scales_within) continue;
    if (best_first) {
      hypotheses.push_back(std::move(*hypothesis));
      continue;
    }
    if (auto verified = verifiedHypothesis(hypothesis->model, image, frame, spending)) return verified;
  }
  if (!best_first) return std::nullopt;
  const std::size_t tried = std::min<std::size_t>(hypotheses.size(), kVerifiedPerDeepImagePattern);
  std::partial_sort(hypotheses.begin(), hypotheses.begin() + static_cast<std::ptrdiff_t>(tried), hypotheses.end(),
                    [](const Hypothesis& a, const Hypothesis& b) { return a.misfit < b.misfit; });
  for (std::size_t h = 0; h < tried && spending.hypotheses < budget.max_hypotheses; ++h) {
    if (auto verified = verifiedHypothesis(hypotheses[h].model, image, frame, spending)) return verified;
  }
  if (spending.hypotheses >= budget.max_hypotheses) spending.exhausted = true;
  return std::nullopt;
}

}  // namespace pattern_search

}  // namespace starcal
