#pragma once
// A night-sky test on the ground (or a camera in space): the time and place every door takes
// (--time, --site, the air, --velocity-kms, --altitude-deg, --sky-model), the pointings of a
// rendered ground test, and the experiment that measures what the atmosphere does to a
// calibration (`starcal experiment ground`).
#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "starcal/attitude.hpp"
#include "starcal/catalog.hpp"
#include "starcal/experiment.hpp"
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

// `starcal experiment ground`: the he2016 camera in rendered ground tests of one night at one
// site (`sky`: its time, place and air), its boresight at each of kGroundTestAltitudesDeg,
// identified against the observed sky, then calibrated (the joint radial model, the paper's
// camera) twice: against each frame's observed sky, and against the catalog places as a
// calibration that knows nothing of the atmosphere would.
inline constexpr double kGroundTestAltitudesDeg[] = {20.0, 30.0, 45.0, 60.0, 80.0};
// The night of the experiment when none is given: a mountain site at 40 deg N, the equinox.
SkyOptions defaultGroundTestSky();

struct GroundTestFit {
  OverSeeds f_error_um, cx_error_um, cy_error_um, rms_after_arcsec;
  double f_standard_error_um = 0.0;  // mean over the seeds
  int determined_seeds = 0;
  std::string reason;  // why a seed was not determined (the first)
};
struct GroundTestRow {
  double altitude_deg = 0.0;
  int frames_identified = 0, frames = 0;  // over the seeds
  GroundTestFit observed, catalog;        // with the corrections, and without
};
std::vector<GroundTestRow> runGroundTestExperiment(const Sensor& sensor, const StarCatalog& catalog, const SkyOptions& sky,
                                                   int frames, int seeds, std::uint64_t first_seed,
                                                   const std::function<void(const std::string&)>& progress = {});
nlohmann::json toJson(const std::vector<GroundTestRow>& rows, const SkyOptions& sky, const Sensor& sensor);
std::string groundTestTableMarkdown(const std::vector<GroundTestRow>& rows, const SkyOptions& sky, const Sensor& sensor,
                                    int frames);

}  // namespace starcal
