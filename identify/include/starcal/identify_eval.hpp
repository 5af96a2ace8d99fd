#pragma once
// Identification results against render truth.
#include <nlohmann/json.hpp>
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

// A match is wrong when its catalog star is not within `radius_px` of the spot in the truth.
IdentifyEvaluation evaluateIdentification(const std::vector<FrameIdentification>& frames, double radius_px = 3.0);

}  // namespace starcal
