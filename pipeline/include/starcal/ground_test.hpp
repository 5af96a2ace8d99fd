#pragma once
// A night-sky test on the ground (or a camera in space): the time and place every door takes
// (--time, --site, the air, --velocity-kms, --altitude-deg, --sky-model), the pointings of a
// rendered ground test, and the experiment that measures what the atmosphere does to a
// calibration (`starcal experiment ground`).
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "starcal/attitude.hpp"
#include "starcal/observation.hpp"
#include "starcal/sky.hpp"

namespace starcal {

// What a command is told of its frames' sky.
struct SkyOptions {
  SkyConditions where;                  // --site or --velocity-kms, and the air
  std::optional<std::string> time_utc;  // --time: every frame's; unset: each image's own date
  // Rendered ground tests: the boresight's altitude (random azimuth and roll); unset, random
  // attitudes at least kLowestRenderedAltitudeDeg above the horizon.
  std::optional<double> altitude_deg;
  SkyModel sky_model = SkyModel::kObserved;  // --sky-model: what the calibration fits against
  bool given() const { return where.located() || time_utc || altitude_deg || sky_model != SkyModel::kObserved; }
  // UsageError naming the option: the conditions' own rules, a malformed --time, an altitude
  // outside kLowestRenderedAltitudeDeg..90, or an altitude without a site.
  void validate() const;
  // Rendered frames: a site or velocity needs --time (a rendered frame has no date of its own).
  void validateForRendering() const;
  // The observation of every frame (--time and a place), when there is one.
  std::optional<Observation> everyFrame() const;
};
// run.json's record of the options (only those given: a run without them records nothing).
nlohmann::json toJson(const SkyOptions& options);

inline constexpr double kLowestRenderedAltitudeDeg = 20.0;

// `count` attitudes of a ground test from `seed`: boresights at `altitude_deg` (or uniform over
// the sky above kLowestRenderedAltitudeDeg when unset), azimuths and rolls uniform; in ICRS.
std::vector<Attitude> groundTestAttitudes(int count, std::uint64_t seed, const ObservedSky& sky,
                                          std::optional<double> altitude_deg);

}  // namespace starcal
