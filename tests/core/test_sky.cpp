// The sky a camera sees: apparent and observed places through ERFA. (astropy's AltAz frame is
// the reference for observed places to 10 mas: tests/python/test_observed_sky.py.)
#include <gtest/gtest.h>

#include <cmath>

#include "starcal/error.hpp"
#include "starcal/sky.hpp"

namespace starcal {
namespace {

constexpr double kArcsecPerRad = 180.0 / M_PI * 3600.0;

Observation groundTest(double pressure_hpa = 1013.25) {
  Observation observation;
  observation.time_utc = "2024-03-20T22:00:00";
  observation.where.site = Site{40.0, -105.0, 1600.0};
  observation.where.pressure_hpa = pressure_hpa;
  observation.where.temperature_c = 10.0;
  return observation;
}

// The catalog direction of the point at `altitude_deg`, `azimuth_deg` without aberration or
// refraction.
Eigen::Vector3d icrsOf(const ObservedSky& sky, double azimuth_deg, double altitude_deg) {
  const double az = azimuth_deg * M_PI / 180.0, alt = altitude_deg * M_PI / 180.0;
  const Eigen::Vector3d enu(std::cos(alt) * std::sin(az), std::cos(alt) * std::cos(az), std::sin(alt));
  return sky.horizonFromIcrs().transpose() * enu;
}

double arcsecBetween(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b)) * kArcsecPerRad;
}

TEST(ObservedSky, TheHorizonRotationIsARotationAndPutsTheZenithUp) {
  const ObservedSky sky(groundTest());
  const Eigen::Matrix3d r = sky.horizonFromIcrs();
  EXPECT_LT((r * r.transpose() - Eigen::Matrix3d::Identity()).norm(), 1e-12);
  EXPECT_NEAR(r.determinant(), 1.0, 1e-12);
  EXPECT_NEAR(sky.zenith().norm(), 1.0, 1e-12);
  // The zenith's declination is the site's latitude (to precession and nutation, < 0.4 deg by 2024).
  EXPECT_NEAR(std::asin(sky.zenith()[2]) * 180.0 / M_PI, 40.0, 0.4);
}

TEST(ObservedSky, RefractionLiftsAStarAt45DegreesByAboutAMinuteAndLeavesItsAzimuth) {
  const ObservedSky air(groundTest(835.0)), vacuum(groundTest(0.0));
  const Eigen::Vector3d star = icrsOf(air, 123.0, 45.0);
  const HorizonPlace with = air.horizonPlace(star), without = vacuum.horizonPlace(star);
  const double lift_arcsec = (with.altitude_deg - without.altitude_deg) * 3600.0;
  // 835 hPa, 10 C: 58.3" at 1013 hPa, 0 C scaled by the density, about 47".
  EXPECT_GT(lift_arcsec, 43.0);
  EXPECT_LT(lift_arcsec, 51.0);
  EXPECT_NEAR(with.azimuth_deg, without.azimuth_deg, 1e-6);
}

TEST(ObservedSky, WithoutAirOnlyAberrationMovesAStar) {
  const ObservedSky vacuum(groundTest(0.0));
  for (double altitude : {20.0, 50.0, 85.0}) {
    const Eigen::Vector3d star = icrsOf(vacuum, 200.0, altitude);
    const double moved = arcsecBetween(star, vacuum.observedDirection(star));
    EXPECT_GT(moved, 1.0) << altitude;     // the Earth's 30 km/s is never along every line of sight
    EXPECT_LT(moved, 20.5 + 0.4) << altitude;  // v/c of the orbit and of the site's rotation
  }
}

TEST(ObservedSky, RefractionCompressesAVerticalPairAsItsSlopeSays) {
  const ObservedSky air(groundTest(1013.25)), vacuum(groundTest(0.0));
  const Eigen::Vector3d low = icrsOf(air, 80.0, 35.0), high = icrsOf(air, 80.0, 45.0);
  const double compression =
      arcsecBetween(vacuum.observedDirection(low), vacuum.observedDirection(high)) -
      arcsecBetween(air.observedDirection(low), air.observedDirection(high));
  // R = A tan z with A about 58" (1013 hPa, 10 C: 56"): R(55 deg) - R(45 deg) = A (1.428 - 1).
  EXPECT_NEAR(compression, 56.0 * (std::tan(55.0 * M_PI / 180.0) - 1.0), 3.0);
}

TEST(ObservedSky, ACameraInSpaceAtRestSeesTheEarthsAberrationAndItsOwnVelocityAddsToIt) {
  Observation rest;
  rest.time_utc = "2025-06-01T00:00:00Z";
  rest.where.velocity_kms = Eigen::Vector3d::Zero();
  Observation orbiting = rest;
  orbiting.where.velocity_kms = Eigen::Vector3d(0.0, 7.6, 0.0);
  const ObservedSky at_rest(rest), in_orbit(orbiting);
  const Eigen::Vector3d along_x = Eigen::Vector3d::UnitX();
  // 7.6 km/s across a star's line of sight moves it by v/c = 5.2" more or less.
  const double extra = arcsecBetween(at_rest.observedDirection(along_x), in_orbit.observedDirection(along_x));
  EXPECT_NEAR(extra, 7.6 / 299792.458 * kArcsecPerRad, 0.05);
  EXPECT_LT(arcsecBetween(along_x, at_rest.observedDirection(along_x)), 20.6);
  EXPECT_FALSE(at_rest.onGround());
  EXPECT_THROW(at_rest.horizonPlace(along_x), std::logic_error);
}

TEST(ObservedSky, AnObservedCatalogKeepsItsPositionsAndChecksumAndMovesItsUnits) {
  std::vector<CatalogStar> stars(2);
  stars[0].id = hrStar(1);
  stars[0].ra_deg = 10.0, stars[0].dec_deg = 20.0, stars[0].vmag = 3.0;
  stars[1].id = hrStar(2);
  stars[1].ra_deg = 200.0, stars[1].dec_deg = -10.0, stars[1].vmag = 4.0;
  for (auto& star : stars) {
    const double ra = star.ra_deg * M_PI / 180.0, dec = star.dec_deg * M_PI / 180.0;
    star.unit = Eigen::Vector3d(std::cos(dec) * std::cos(ra), std::cos(dec) * std::sin(ra), std::sin(dec));
  }
  const StarCatalog catalog(stars);
  const ObservedSky sky(groundTest());
  const StarCatalog observed = observedCatalog(catalog, sky);
  EXPECT_EQ(observed.contentsChecksum(), catalog.contentsChecksum());
  EXPECT_EQ(observed.stars()[1].ra_deg, 200.0);
  EXPECT_LT((observed.stars()[0].unit - sky.observedDirection(catalog.stars()[0].unit)).norm(), 1e-15);
  EXPECT_GT(arcsecBetween(observed.stars()[0].unit, catalog.stars()[0].unit), 1.0);
}

TEST(ObservedSky, AnObservationSurvivesItsJson) {
  Observation observation = groundTest();
  observation.time_source = "given (--time)";
  observation.where.relative_humidity = 0.4;
  observation.where.ut1_minus_utc_s = 0.12;
  const nlohmann::json json = toJson(observation);
  const Observation back = observationFromJson(FieldReader(json, "frame.id.json"));
  EXPECT_EQ(back.time_utc, observation.time_utc);
  EXPECT_EQ(back.where.site->longitude_deg, -105.0);
  EXPECT_EQ(*back.where.pressure_hpa, 1013.25);
  EXPECT_EQ(back.where.ut1_minus_utc_s, 0.12);
  const Eigen::Vector3d star(0.3, 0.4, std::sqrt(0.75));
  EXPECT_EQ(ObservedSky(back).observedDirection(star), ObservedSky(observation).observedDirection(star));
  EXPECT_NE(std::string(json["corrections"]).find("refraction (1013.25 hPa, 10 C"), std::string::npos);
}

TEST(ObservedSky, DefaultAirIsTheStandardAtmosphereAtTheSitesHeight) {
  SkyConditions where;
  where.site = Site{0.0, 0.0, 0.0};
  EXPECT_NEAR(where.pressureHpa(), 1013.25, 1e-9);
  EXPECT_NEAR(where.temperatureC(), 15.0, 1e-9);
  where.site->height_m = 2000.0;
  EXPECT_NEAR(where.pressureHpa(), 795.0, 0.5);  // ISO 2533: 794.95 hPa at 2 km
  EXPECT_NEAR(where.temperatureC(), 2.0, 1e-9);
}

TEST(ObservedSky, BadTimesSitesAndConditionsAreRefusedNamingTheOption) {
  EXPECT_THROW(julianYearOfUtc("2024-03-20T22:00:00+02:00"), UsageError);  // a zone is not UTC
  EXPECT_THROW(julianYearOfUtc("2024-02-30T22:00:00"), UsageError);
  EXPECT_THROW(julianYearOfUtc("yesterday"), UsageError);
  EXPECT_NEAR(julianYearOfUtc("2000-01-01T12:00:00Z"), 2000.0, 1e-12);
  EXPECT_THROW(siteFromString("40,-105"), UsageError);
  EXPECT_THROW(siteFromString("95,0,0"), UsageError);
  try {
    siteFromString("40;-105;1600");
    FAIL();
  } catch (const UsageError& error) {
    EXPECT_NE(std::string(error.what()).find("--site"), std::string::npos);
  }
  SkyConditions both;
  both.site = Site{};
  both.velocity_kms = Eigen::Vector3d::Zero();
  EXPECT_THROW(both.validate(), UsageError);
  SkyConditions humid;
  humid.relative_humidity = 1.5;
  EXPECT_THROW(humid.validate(), UsageError);
  Observation nowhere;
  nowhere.time_utc = "2024-03-20T22:00:00";
  EXPECT_THROW(ObservedSky{nowhere}, UsageError);
}

}  // namespace
}  // namespace starcal
