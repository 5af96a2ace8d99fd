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
  int solved = 0;             // solved with every match right: at least 5 (tracked: 3)
  int frames_with_wrong = 0;  // solved but with at least one wrong match
  int failed = 0;             // not solved
  int wrong_matches = 0, matches_total = 0;
  double matches_per_solved_frame_median = 0;
  double boresight_error_arcsec_median = 0, boresight_error_arcsec_p95 = 0;
  double roll_error_arcsec_median = 0, roll_error_arcsec_p95 = 0;
  double focal_scale_error_median_abs = 0;
  double time_ms_median = 0, time_ms_p99 = 0, time_ms_max = 0;
  struct Failure {
    int frame = 0;
    std::string reason;
  };
  std::vector<Failure> failures;  // the first 50, failed or with wrong matches

  double solvedRate() const { return frames ? double(solved) / frames : 0.0; }
  double wrongRate() const { return frames ? double(frames_with_wrong) / frames : 0.0; }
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

// One frame's identification against its truth: what the evaluation counts, and what the run's
// frame table (frames.csv) lists, so that a campaign's shards are evaluated as one from it.
struct IdentificationOutcome {
  bool solved = false;  // by the identifier (right or wrong)
  bool tracked = false;  // from an attitude hint (Identification::mode "tracking")
  int matches = 0, wrong_matches = 0;
  // Solved with every match right only:
  double boresight_error_arcsec = 0, roll_error_arcsec = 0, focal_scale_error = 0;
  double time_ms = 0;
  std::string failure;  // not solved: the reason; wrong matches: each said
  bool allRight() const { return solved && wrong_matches == 0; }
  // What an evaluation counts solved: every match right, at least 5 of them (lost in space) or
  // the 3 that confirm a hint (tracking).
  bool countsAsSolved() const;
};
// A match is wrong when its catalog star is not within `radius_px` of the spot in the truth.
IdentificationOutcome identificationOutcome(const FrameIdentification& frame, double radius_px = 3.0);
// The evaluation of frames from their outcomes, in order (failures numbered by that order).
IdentifyEvaluation evaluateOutcomes(const std::vector<IdentificationOutcome>& outcomes);
IdentifyEvaluation evaluateIdentification(const std::vector<FrameIdentification>& frames, double radius_px = 3.0);
// Without times the JSON depends on the data alone (summary.json of a resumed run is identical).
nlohmann::json toJson(const IdentifyEvaluation& evaluation, bool with_times = true);
std::string toText(const IdentifyEvaluation& evaluation);

}  // namespace starcal
