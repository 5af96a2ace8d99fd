#pragma once
// Verification of a pattern hypothesis (the match grown from the pattern outwards, the camera
// refitted as stars join, the checks that chance cannot explain it), apart from the search that
// proposes hypotheses (identify.cpp), as astrometry.net keeps verify.c apart from solver.c.
// Internal to the identify library.
#include <Eigen/Core>
#include <chrono>
#include <cmath>
#include <vector>

#include "starcal/identify.hpp"

namespace starcal::verification {

inline double angleBetween(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}


// Spots binned on a coarse grid, for nearest-spot queries during verification.
class SpotGrid {
 public:
  SpotGrid(const SpotList& spots, int cell_px) : spots_(spots), cell_(cell_px) {
    nx_ = spots.width_px / cell_ + 1;
    ny_ = spots.height_px / cell_ + 1;
    cells_.assign(static_cast<std::size_t>(nx_) * ny_, {});
    for (int i = 0; i < static_cast<int>(spots.spots.size()); ++i) {
      cells_[cellOf(spots.spots[i].x_px, spots.spots[i].y_px)].push_back(i);
    }
  }
  // Nearest spot within radius of (x, y), or -1.
  int nearest(double x, double y, double radius) const {
    int best = -1;
    double best_d2 = radius * radius;
    const int cx0 = std::clamp(static_cast<int>((x - radius) / cell_), 0, nx_ - 1);
    const int cx1 = std::clamp(static_cast<int>((x + radius) / cell_), 0, nx_ - 1);
    const int cy0 = std::clamp(static_cast<int>((y - radius) / cell_), 0, ny_ - 1);
    const int cy1 = std::clamp(static_cast<int>((y + radius) / cell_), 0, ny_ - 1);
    for (int cy = cy0; cy <= cy1; ++cy) {
      for (int cx = cx0; cx <= cx1; ++cx) {
        for (int i : cells_[cy * nx_ + cx]) {
          const double dx = spots_.spots[i].x_px - x, dy = spots_.spots[i].y_px - y;
          const double d2 = dx * dx + dy * dy;
          if (d2 < best_d2) {
            best_d2 = d2;
            best = i;
          }
        }
      }
    }
    return best;
  }

 private:
  std::size_t cellOf(double x, double y) const {
    const int cx = std::clamp(static_cast<int>(x / cell_), 0, nx_ - 1);
    const int cy = std::clamp(static_cast<int>(y / cell_), 0, ny_ - 1);
    return static_cast<std::size_t>(cy) * nx_ + cx;
  }
  const SpotList& spots_;
  int cell_, nx_, ny_;
  std::vector<std::vector<int>> cells_;
};

struct Model {
  Eigen::Matrix3d rotation;  // camera from inertial
  CameraModel camera;
};

struct Pair {
  int spot;
  int catalog_index;
};

// What the whole verification works with, so the helpers take one argument instead of six.
struct Frame {
  const SpotList& spots;
  const SpotGrid& grid;
  const StarCatalog& catalog;
  const CameraModel& nominal;
  const IdentifyOptions& options;
};

// A hypothesis after verification: accepted (ok) or not, with its fit and its matches.
struct Verified {
  bool ok = false;
  Model model;
  std::vector<Pair> pairs;
  double rms_px = 0.0;
  int predicted = 0;
  double false_match_probability = 1.0;
  bool principal_point_fitted = false;
};

// Grows the match from the pattern outwards, refitting the camera as more stars join, then
// accepts the hypothesis only if the camera is plausible and chance cannot explain the matches.
// The first round reaches at least `pattern_radius_px` from the centre, so that it holds the
// spots the hypothesis was made from however large their pattern.
Verified verify(Model model, const Eigen::Vector2d& pattern_centre, double pattern_radius_px, const Frame& frame);

// An accepted fit whose matches stop short of the frame (the focal length and the distortion
// traded against each other on the inner stars: residuals far above the centroid noise, the outer
// predictions tens of pixels off) is grown outwards with wide windows until no more stars join,
// then verified again from there. The grown fit replaces it when it matches more stars.
Verified grownOutwards(const Verified& accepted, const Eigen::Vector2d& pattern_centre, const Frame& frame);

// A tracking hypothesis whose camera is known (the frame before's estimate): only the attitude
// is refitted, over the whole frame at once, then judged by the same chance probability and
// checks as verify(): the cost of one match and three fits instead of a grown verification.
Verified verifyTracked(Model model, const Frame& frame);

// The spots patterns are formed from (and tracking pairs): the brightest point-like ones.
std::vector<int> patternSpots(const SpotList& spots, const CameraModel& nominal, const IdentifyOptions& options);
// What every identification of a frame records whatever its outcome: the image, its size, the
// camera and catalog (with its epoch) it was identified with, and the time since `start`.
void recordFrame(Identification& id, const SpotList& spots, const CameraModel& nominal, const StarCatalog& catalog,
                 std::chrono::steady_clock::time_point start);
// An accepted hypothesis into the identification: attitude, camera, matches and their statistics.
void recordSolution(Identification& id, const Verified& verified, const Frame& frame);

}  // namespace starcal::verification
