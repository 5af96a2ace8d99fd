#include <Eigen/SVD>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>

#include "starcal/identify.hpp"

namespace starcal {
namespace {

double angleBetween(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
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

Eigen::Matrix3d smallRotation(const Eigen::Vector3d& angles) {
  const double angle = angles.norm();
  if (angle < 1e-15) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(angle, angles / angle).toRotationMatrix();
}

// Which camera parameters the data can carry: few stars fit attitude and focal length only.
enum FreeParameters { kAttitudeFocal = 4, kWithDistortion = 5, kWithPrincipalPoint = 7 };

Model applyStep(const Model& model, const Eigen::VectorXd& step) {
  Model out = model;
  out.rotation = smallRotation(step.head<3>()) * model.rotation;
  out.camera.focal_mm += step[3];
  if (step.size() > 4) out.camera.q1 += step[4];
  if (step.size() > 6) {
    out.camera.cx_mm += step[5];
    out.camera.cy_mm += step[6];
  }
  return out;
}

bool residuals(const Model& model, const std::vector<Pair>& pairs, const SpotList& spots, const StarCatalog& catalog,
               Eigen::VectorXd& r) {
  r.resize(2 * static_cast<Eigen::Index>(pairs.size()));
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    const auto pixel = pixelFromBearing(model.camera, model.rotation * catalog.stars()[pairs[i].catalog_index].unit);
    if (!pixel) return false;
    r[2 * i] = spots.spots[pairs[i].spot].x_px - pixel->x();
    r[2 * i + 1] = spots.spots[pairs[i].spot].y_px - pixel->y();
  }
  return true;
}

// Gauss-Newton on pixel residuals with a numerical Jacobian (a handful of parameters).
Model refine(const Model& start, const std::vector<Pair>& pairs, const SpotList& spots, const StarCatalog& catalog,
             int free_parameters) {
  Model model = start;
  const double steps[7] = {1e-6, 1e-6, 1e-6, 1e-4, 1e-7, 1e-4, 1e-4};
  Eigen::VectorXd r0, r1;
  for (int iteration = 0; iteration < 6; ++iteration) {
    if (!residuals(model, pairs, spots, catalog, r0)) return model;
    Eigen::MatrixXd jacobian(r0.size(), free_parameters);
    for (int p = 0; p < free_parameters; ++p) {
      Eigen::VectorXd step = Eigen::VectorXd::Zero(free_parameters);
      step[p] = steps[p];
      if (!residuals(applyStep(model, step), pairs, spots, catalog, r1)) return model;
      jacobian.col(p) = (r1 - r0) / steps[p];
    }
    const Eigen::VectorXd delta = -(jacobian.transpose() * jacobian).ldlt().solve(jacobian.transpose() * r0);
    if (!delta.allFinite()) return model;
    model = applyStep(model, delta);
    if (delta.head<3>().norm() < 1e-9) break;
  }
  return model;
}

struct Verified {
  bool ok = false;
  Model model;
  std::vector<Pair> pairs;
  double rms_px = 0.0;
};

// Grows the match from the pattern outwards, refitting the camera as more stars join, then
// accepts the hypothesis only if enough of the predicted stars are where they should be.
Verified verify(Model model, const Eigen::Vector2d& pattern_centre, const SpotList& spots, const SpotGrid& grid,
                const StarCatalog& catalog, const IdentifyOptions& options) {
  struct Round {
    double reach_px, tolerance_px;
  };
  const double diagonal = std::hypot(spots.width_px, spots.height_px);
  const Round rounds[] = {{0.3 * diagonal, 10.0}, {0.6 * diagonal, 8.0}, {2.0 * diagonal, 5.0}, {2.0 * diagonal, 2.5}};
  Verified result;
  int predicted_count = 0;
  for (const Round& round : rounds) {
    const Attitude attitude = attitudeFromCameraFromInertial(model.rotation);
    const auto predicted = catalog.starsOnDetector(model.camera, attitude, options.verify_magnitude);
    std::vector<Pair> pairs;
    std::vector<int> owner(spots.spots.size(), -1);
    std::vector<double> owner_distance(spots.spots.size(), 1e30);
    predicted_count = 0;
    for (const auto& star : predicted) {
      if ((star.pixel - pattern_centre).norm() > round.reach_px) continue;
      ++predicted_count;
      const int spot = grid.nearest(star.pixel.x(), star.pixel.y(), round.tolerance_px);
      if (spot < 0) continue;
      const double d = std::hypot(spots.spots[spot].x_px - star.pixel.x(), spots.spots[spot].y_px - star.pixel.y());
      if (d < owner_distance[spot]) {  // a spot belongs to its nearest prediction
        owner_distance[spot] = d;
        owner[spot] = star.catalog_index;
      }
    }
    for (int s = 0; s < static_cast<int>(owner.size()); ++s) {
      if (owner[s] >= 0) pairs.push_back({s, owner[s]});
    }
    if (pairs.size() < 4) return result;
    const int free = pairs.size() >= 12 ? kWithPrincipalPoint : pairs.size() >= 8 ? kWithDistortion : kAttitudeFocal;
    model = refine(model, pairs, spots, catalog, free);
    result.pairs = std::move(pairs);
  }
  Eigen::VectorXd r;
  if (!residuals(model, result.pairs, spots, catalog, r)) return result;
  // A spot that sits within the tolerance of a prediction by chance (a neighbour, a false
  // spot) stands out against the fit of all the others: drop such pairs and refit once.
  std::vector<double> norms;
  for (Eigen::Index i = 0; i + 1 < r.size(); i += 2) norms.push_back(std::hypot(r[i], r[i + 1]));
  std::vector<double> sorted = norms;
  std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
  const double limit = std::max(1.0, 5.0 * sorted[sorted.size() / 2]);
  std::vector<Pair> kept;
  for (std::size_t i = 0; i < norms.size(); ++i) {
    if (norms[i] <= limit) kept.push_back(result.pairs[i]);
  }
  if (kept.size() < result.pairs.size() && kept.size() >= 4) {
    const int free = kept.size() >= 12 ? kWithPrincipalPoint : kept.size() >= 8 ? kWithDistortion : kAttitudeFocal;
    model = refine(model, kept, spots, catalog, free);
    result.pairs = std::move(kept);
    if (!residuals(model, result.pairs, spots, catalog, r)) return result;
  }
  result.rms_px = std::sqrt(r.squaredNorm() / std::max<Eigen::Index>(1, r.size() / 2));
  const int matched = static_cast<int>(result.pairs.size());
  result.ok = matched >= options.min_matches && matched >= options.min_match_fraction * predicted_count &&
              result.rms_px < 1.5;
  result.model = model;
  return result;
}

}  // namespace

Eigen::Matrix3d solveWahba(const std::vector<Eigen::Vector3d>& camera_vectors,
                           const std::vector<Eigen::Vector3d>& inertial_vectors, const std::vector<double>& weights) {
  Eigen::Matrix3d b = Eigen::Matrix3d::Zero();
  for (std::size_t i = 0; i < camera_vectors.size(); ++i) {
    b += (weights.empty() ? 1.0 : weights[i]) * camera_vectors[i] * inertial_vectors[i].transpose();
  }
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(b, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  d(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1.0 : 1.0;
  return svd.matrixU() * d * svd.matrixV().transpose();
}

Identification identifyStars(const SpotList& spots, const CameraModel& nominal, const StarCatalog& catalog,
                             const PatternDatabase& database, const IdentifyOptions& options) {
  const auto start_time = std::chrono::steady_clock::now();
  Identification id;
  id.image = spots.image;
  id.width_px = spots.width_px;
  id.height_px = spots.height_px;
  auto finish = [&](Identification& out) -> Identification& {
    out.time_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start_time).count();
    return out;
  };
  const int usable = std::min<int>(options.brightest_spots, static_cast<int>(spots.spots.size()));
  if (usable < 4) {
    id.reason = "too few spots (" + std::to_string(spots.spots.size()) + ") to form a 4-star pattern";
    return finish(id);
  }
  const SpotGrid grid(spots, 32);
  std::vector<Eigen::Vector3d> nominal_bearings(usable);
  for (int i = 0; i < usable; ++i) {
    nominal_bearings[i] = bearingFromPixel(nominal, {spots.spots[i].x_px, spots.spots[i].y_px});
  }
  const auto& stars = catalog.stars();
  std::vector<std::uint32_t> candidates;
  int hypotheses = 0;  // verified in full (the expensive step)
  long lookups = 0;     // candidate patterns looked at
  // Brightest first: all 4-sets of the first k spots before any set that needs spot k+1.
  for (int d = 3; d < usable; ++d) {
    for (int c = 2; c < d; ++c) {
      for (int b = 1; b < c; ++b) {
        for (int a = 0; a < b; ++a) {
          const std::array<int, 4> image_stars = {a, b, c, d};
          const std::array<Eigen::Vector3d, 4> v = {nominal_bearings[a], nominal_bearings[b], nominal_bearings[c],
                                                    nominal_bearings[d]};
          const auto edges = sortedEdges(v);
          if (edges[5] > options.max_pattern_edge_deg * kDegToRad || edges[0] < options.min_pattern_edge_deg * kDegToRad) {
            continue;
          }
          std::array<double, 5> ratios;
          for (int r = 0; r < 5; ++r) ratios[r] = edges[r] / edges[5];
          database.lookup(ratios, candidates);
          for (std::uint32_t candidate : candidates) {
            if (hypotheses >= options.max_hypotheses || ++lookups > 50 * options.max_hypotheses) {
              id.reason = "no pattern hypothesis verified within " + std::to_string(options.max_hypotheses) + " tries";
              return finish(id);
            }
            const auto& pattern = database.pattern(candidate);
            // Scale between the nominal camera's angles and the sky's gives the focal length.
            const std::array<Eigen::Vector3d, 4> w = {stars[pattern.stars[0]].unit, stars[pattern.stars[1]].unit,
                                                      stars[pattern.stars[2]].unit, stars[pattern.stars[3]].unit};
            const auto sky_edges = sortedEdges(w);
            double num = 0, den = 0;
            for (int e = 0; e < 6; ++e) {
              num += sky_edges[e] * edges[e];
              den += edges[e] * edges[e];
            }
            const double scale = num / den;  // sky angle / nominal angle ~ f_nominal / f_true
            if (std::abs(scale - 1.0) > options.max_focal_scale_error) continue;
            // Star correspondence: the permutation whose six angles agree best.
            std::array<int, 4> perm = {0, 1, 2, 3}, best_perm = perm;
            double best_cost = 1e30;
            do {
              double cost = 0;
              for (int i = 0; i < 4; ++i) {
                for (int j = i + 1; j < 4; ++j) {
                  const double diff = angleBetween(v[i], v[j]) * scale - angleBetween(w[perm[i]], w[perm[j]]);
                  cost += diff * diff;
                }
              }
              if (cost < best_cost) {
                best_cost = cost;
                best_perm = perm;
              }
            } while (std::next_permutation(perm.begin(), perm.end()));
            Model model;
            model.camera = nominal;
            model.camera.focal_mm = nominal.focal_mm / scale;
            std::vector<Eigen::Vector3d> camera_vectors, inertial_vectors;
            Eigen::Vector2d centre = Eigen::Vector2d::Zero();
            for (int i = 0; i < 4; ++i) {
              const Spot& spot = spots.spots[image_stars[i]];
              camera_vectors.push_back(bearingFromPixel(model.camera, {spot.x_px, spot.y_px}));
              inertial_vectors.push_back(w[best_perm[i]]);
              centre += Eigen::Vector2d(spot.x_px, spot.y_px) / 4.0;
            }
            model.rotation = solveWahba(camera_vectors, inertial_vectors);
            // A mirrored or mismatched pattern cannot be rotated onto the sky.
            double worst = 0;
            for (int i = 0; i < 4; ++i) {
              worst = std::max(worst, angleBetween(model.rotation * inertial_vectors[i], camera_vectors[i]));
            }
            if (worst > 0.5 * kDegToRad) continue;
            ++hypotheses;
            const Verified verified = verify(model, centre, spots, grid, catalog, options);
            if (!verified.ok) continue;
            id.solved = true;
            id.attitude = attitudeFromCameraFromInertial(verified.model.rotation);
            id.camera_estimate = verified.model.camera;
            id.focal_scale = verified.model.camera.focal_mm / nominal.focal_mm;
            id.residual_rms_px = verified.rms_px;
            for (const auto& pair : verified.pairs) {
              const Spot& spot = spots.spots[pair.spot];
              id.matches.push_back({pair.spot, stars[pair.catalog_index].hr, spot.x_px, spot.y_px});
            }
            std::sort(id.matches.begin(), id.matches.end(), [](auto& x, auto& y) { return x.spot < y.spot; });
            return finish(id);
          }
        }
      }
    }
  }
  id.reason = "no 4-star pattern of the brightest spots matched the catalog";
  return finish(id);
}

}  // namespace starcal
