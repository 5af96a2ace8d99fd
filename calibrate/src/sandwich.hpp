#pragma once
// The pair sums of the parameter covariance's sandwich (bread, meat), from the stars measured at
// the fit, frame by frame.
#include <unordered_map>
#include <vector>

#include "pair_model.hpp"
#include "starcal/calibrate.hpp"

namespace starcal::calib {

// The pair sums of the covariance's sandwich: the pair terms themselves, needed once per fit.
template <int N>
struct SandwichSums {
  Matrix<N> pair_dyadic = Matrix<N>::Zero();  // - sum over pairs of s s^T
  Matrix<N> bread = Matrix<N>::Zero();        // lower triangle of sum psi'(r) g g^T
  std::unordered_map<StarId, Vector<N>, StarIdHash> catalog_star_scores;  // sum of s over the pairs of each catalog star
};

// One frame's pairs added to the sandwich sums, from its stars measured at the fit. Each row's
// pair terms (residual r, weight, gradient g, score s = weight r g) are computed over coordinate
// arrays, in the operation order of pairTerm, so that the compiler vectorises them; they are
// then summed pair by pair, in order.
template <int N>
void addFrameSandwich(const CalibrationFrame& frame, const std::vector<Measured<N>>& measured, double robust_scale, SandwichSums<N>& sums);

}  // namespace starcal::calib
