#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <fstream>

#include "starcal/catalog.hpp"
#include "starcal/error.hpp"

namespace starcal {
namespace {

const StarCatalog& bundled() {
  static const StarCatalog catalog = StarCatalog::load(defaultCatalogPath());
  return catalog;
}

TEST(Catalog, BundledBrightStarCatalogueHasAllStarsAndFamousOnes) {
  const auto& catalog = bundled();
  EXPECT_EQ(catalog.stars().size(), 9096u);
  const auto& sirius = catalog.stars()[catalog.indexOf(hrStar(2491))];
  EXPECT_NEAR(sirius.vmag, -1.46, 1e-9);
  EXPECT_NEAR(sirius.ra_deg, 101.2875, 1e-3);
  EXPECT_NEAR(sirius.dec_deg, -16.7161, 1e-3);
  EXPECT_NE(sirius.name.find("CMa"), std::string::npos);
  const auto& vega = catalog.stars()[catalog.indexOf(hrStar(7001))];
  EXPECT_NEAR(vega.vmag, 0.03, 1e-9);
  const auto& polaris = catalog.stars()[catalog.indexOf(hrStar(424))];
  EXPECT_GT(polaris.dec_deg, 89.0);
  EXPECT_EQ(catalog.indexOf(hrStar(999999)), -1);
}

TEST(Catalog, ConeQueryMatchesBruteForce) {
  const auto& catalog = bundled();
  std::mt19937_64 rng(11);
  for (int trial = 0; trial < 300; ++trial) {
    const Attitude a = randomAttitude(rng);
    Eigen::Vector3d centre = unitVectorFromRaDec(a.ra_deg, a.dec_deg);
    if (trial < 4) centre = Eigen::Vector3d(0, 0, trial % 2 ? 1 : -1);  // the poles
    const double radius = (3.0 + trial % 25) * kDegToRad;
    auto found = catalog.queryCone(centre, radius, 6.5);
    std::sort(found.begin(), found.end());
    std::vector<int> expected;
    for (int i = 0; i < static_cast<int>(catalog.stars().size()); ++i) {
      const auto& s = catalog.stars()[i];
      if (s.vmag <= 6.5 && s.unit.dot(centre) >= std::cos(radius)) expected.push_back(i);
    }
    EXPECT_EQ(found, expected) << "trial " << trial;
  }
}

TEST(Catalog, StarsOnDetectorMatchesBruteForceProjectionThroughDistortedCamera) {
  const auto& catalog = bundled();
  const CameraModel camera{44.43, 0.15, 0.15, 0.015, 1024, 1024, 5e-4, 0, 0};
  std::mt19937_64 rng(5);
  for (int trial = 0; trial < 100; ++trial) {
    const Attitude a = randomAttitude(rng);
    const auto visible = catalog.starsOnDetector(camera, a, 99.0);
    std::vector<int> found;
    for (const auto& v : visible) found.push_back(v.catalog_index);
    std::sort(found.begin(), found.end());
    std::vector<int> expected;
    const Eigen::Matrix3d r = cameraFromInertial(a);
    for (int i = 0; i < static_cast<int>(catalog.stars().size()); ++i) {
      const auto pixel = pixelFromBearing(camera, r * catalog.stars()[i].unit);
      if (pixel && isOnDetector(camera, *pixel)) expected.push_back(i);
    }
    EXPECT_EQ(found, expected) << "trial " << trial;
  }
}

std::string writeTemporary(const std::string& name, const std::string& content) {
  const auto path = (std::filesystem::temp_directory_path() / name).string();
  std::ofstream(path) << content;
  return path;
}

TEST(Catalog, MalformedCatalogsAreRefusedWithFileAndLine) {
  const auto expect_error = [](const std::string& content, const std::string& fragment) {
    const std::string path = writeTemporary("starcal_bad_catalog.csv", content);
    try {
      StarCatalog::load(path);
      FAIL() << "no error for " << content;
    } catch (const InputError& error) {
      EXPECT_NE(std::string(error.what()).find(fragment), std::string::npos) << error.what();
      EXPECT_NE(std::string(error.what()).find(path), std::string::npos);
    }
  };
  expect_error("", "not a starcal catalog");
  expect_error("hr,ra_deg,dec_deg,vmag,name\n", "holds no stars");
  expect_error("hr,ra_deg,dec_deg,vmag,name\n1,abc,3,4,x\n", ":2: field 'ra_deg' is not a number");
  expect_error("hr,ra_deg,dec_deg,vmag,name\n1,10,95,4,x\n", "dec_deg outside");
  expect_error("hr,ra_deg,dec_deg,vmag,name\n1,10,5,4,x\n1,11,5,4,y\n", "more than once");
  expect_error("hr,ra_deg,dec_deg,vmag,name\n1,10,5,nan,x\n", "vmag");
  EXPECT_THROW(StarCatalog::load("/nonexistent/catalog.csv"), InputError);
  std::filesystem::remove(std::filesystem::temp_directory_path() / "starcal_bad_catalog.csv");
}

}  // namespace
}  // namespace starcal
