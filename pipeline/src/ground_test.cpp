#include "starcal/ground_test.hpp"

#include <cmath>
#include <random>

#include "starcal/error.hpp"

namespace starcal {

void SkyOptions::validate() const {
  where.validate();
  if (time_utc) julianYearOfUtc(*time_utc, "--time");
  if (altitude_deg) {
    if (!where.site) throw UsageError("--altitude-deg points a camera on the ground: give --site");
    if (!(*altitude_deg >= kLowestRenderedAltitudeDeg && *altitude_deg <= 90.0)) {
      throw UsageError("--altitude-deg: " + std::to_string(*altitude_deg) + " is outside " +
                       std::to_string(static_cast<int>(kLowestRenderedAltitudeDeg)) + " to 90");
    }
  }
}

void SkyOptions::validateForRendering() const {
  validate();
  if (where.located() && !time_utc) {
    throw UsageError(std::string(where.site ? "--site" : "--velocity-kms") +
                     ": a rendered frame has no date of its own: give --time");
  }
}

std::optional<Observation> SkyOptions::everyFrame() const {
  if (!where.located() || !time_utc) return std::nullopt;
  return Observation{*time_utc, "given (--time)", where};
}

nlohmann::json toJson(const SkyOptions& options) {
  nlohmann::json json = nlohmann::json::object();
  if (options.time_utc) json["time_utc"] = *options.time_utc;
  if (options.where.located()) {
    Observation somewhere{options.time_utc.value_or(""), "", options.where};
    json["where"] = toJson(somewhere);
    json["where"].erase("time_utc");
    json["where"].erase("time_source");
    json["where"].erase("corrections");
  }
  if (options.altitude_deg) json["altitude_deg"] = *options.altitude_deg;
  if (options.sky_model != SkyModel::kObserved) json["sky_model"] = toString(options.sky_model);
  return json;
}

std::vector<Attitude> groundTestAttitudes(int count, std::uint64_t seed, const ObservedSky& sky,
                                          std::optional<double> altitude_deg) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> turn(0.0, 2.0 * kPi);
  // Uniform over the cap above the lowest altitude: sin(altitude) uniform.
  std::uniform_real_distribution<double> height(std::sin(kLowestRenderedAltitudeDeg * kDegToRad), 1.0);
  const Eigen::Matrix3d icrs_from_horizon = sky.horizonFromIcrs().transpose();
  std::vector<Attitude> attitudes;
  for (int i = 0; i < count; ++i) {
    const double azimuth = turn(rng);
    const double altitude = altitude_deg ? *altitude_deg * kDegToRad : std::asin(height(rng));
    const Eigen::Vector3d east_north_up(std::cos(altitude) * std::sin(azimuth), std::cos(altitude) * std::cos(azimuth),
                                        std::sin(altitude));
    Attitude attitude;
    raDecFromUnitVector(icrs_from_horizon * east_north_up, attitude.ra_deg, attitude.dec_deg);
    attitude.roll_deg = turn(rng) * kRadToDeg;
    attitudes.push_back(attitude);
  }
  return attitudes;
}

}  // namespace starcal
