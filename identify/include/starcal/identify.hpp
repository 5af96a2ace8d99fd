#pragma once
// The identify stage: lost-in-space star identification for a camera that is not calibrated.
//
// Patterns of four stars are matched by the five ratios of their sorted inter-star angles
// (scale-free, so an unknown focal length of several % does not matter), then every hypothesis
// is verified by fitting attitude, focal length and radial distortion to it and predicting where
// the other catalog stars must fall. A frame is solved only when enough predictions are found.
#include <array>
#include <cstdint>
#include <vector>

#include "starcal/catalog.hpp"
#include "starcal/sensor.hpp"
#include "starcal/types.hpp"

namespace starcal {

struct PatternDatabaseOptions {
  double max_magnitude = 6.5;      // catalog stars that may form patterns
  double density_radius_deg = 10.0;  // keep at most density_count stars (brightest) ...
  int density_count = 10;            // ... within this radius of any kept star
  double max_edge_deg = 16.0;      // largest inter-star angle within a pattern
  double ratio_tolerance = 0.02;   // edge-ratio tolerance the bins are sized for
};

class PatternDatabase {
 public:
  static PatternDatabase build(const StarCatalog& catalog, const PatternDatabaseOptions& options);

  struct Pattern {
    std::array<std::uint16_t, 4> stars;  // catalog indices
  };
  // Patterns whose edge ratios lie within the tolerance of `ratios`.
  void lookup(const std::array<double, 5>& ratios, std::vector<std::uint32_t>& out) const;
  const Pattern& pattern(std::uint32_t index) const { return patterns_[index]; }
  std::size_t size() const { return patterns_.size(); }
  std::size_t memoryBytes() const;
  const PatternDatabaseOptions& options() const { return options_; }

 private:
  std::uint64_t keyOf(const std::array<int, 5>& bins) const;
  PatternDatabaseOptions options_;
  double bin_width_ = 0.04;
  std::vector<Pattern> patterns_;
  std::vector<std::array<float, 5>> ratios_;
  std::vector<std::pair<std::uint64_t, std::uint32_t>> index_;  // sorted by key
};

// Sorted six inter-star angles of four unit vectors and the five ratios to the largest.
std::array<double, 6> sortedEdges(const std::array<Eigen::Vector3d, 4>& vectors);

struct IdentifyOptions {
  int brightest_spots = 13;         // patterns are formed from these
  double max_pattern_edge_deg = 15.0;  // in the nominal camera's angles
  double min_pattern_edge_deg = 0.5;   // closer pairs make ratios unstable
  double max_focal_scale_error = 0.10;  // accept focal lengths within +-10 % of nominal
  double verify_magnitude = 6.5;    // predicted catalog stars down to this magnitude
  int min_matches = 6;
  double min_match_fraction = 0.3;  // of the predicted stars that must be found
  int max_hypotheses = 400;          // verification budget per frame
};

// Identifies the spots of one frame with the catalog, knowing only the nominal camera.
Identification identifyStars(const SpotList& spots, const CameraModel& nominal, const StarCatalog& catalog,
                             const PatternDatabase& database, const IdentifyOptions& options = {});

// Attitude from matched directions (Wahba's problem, SVD): camera = R * inertial.
Eigen::Matrix3d solveWahba(const std::vector<Eigen::Vector3d>& camera_vectors,
                           const std::vector<Eigen::Vector3d>& inertial_vectors,
                           const std::vector<double>& weights = {});

}  // namespace starcal
