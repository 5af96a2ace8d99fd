#pragma once
// Identification results against render truth.
#include <nlohmann/json.hpp>
#include <cstdint>
#include <string>
#include <vector>

#include "starcal/types.hpp"

namespace starcal {

struct FrameIdentification {
  FrameTruth truth;
  Identification identification;
};

struct IdentifyEvaluation {
  int frames = 0;
  int solved = 0;            // solved with at least 5 matches, all correct
  int frames_with_wrong = 0;  // solved but with at least one wrong match
  nlohmann::json report;
  std::string text;
};

// Test conditions for identification: drop a fraction of the spots, add false ones (as bright
// as the 4th, 5th, ... brightest real spot, so that they compete for the patterns), mirror the
// frame left-right. Spots stay sorted brightest first. Seeded, so runs repeat.
struct SpotPerturbation {
  double drop_fraction = 0.0;
  int false_spots = 0;
  bool mirror = false;
};
void perturbSpots(SpotList& spots, const SpotPerturbation& perturbation, std::uint64_t seed);

// A match is wrong when its catalog star is not within `radius_px` of the spot in the truth.
IdentifyEvaluation evaluateIdentification(const std::vector<FrameIdentification>& frames, double radius_px = 3.0);

}  // namespace starcal
