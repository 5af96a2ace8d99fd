#include <cmath>

#include "fuzz_common.hpp"
#include "starcal/catalog.hpp"
#include "starcal/error.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = scratchFile(data, size, ".csv");
  try {
    const starcal::StarCatalog catalog = starcal::StarCatalog::load(path);
    // Whatever loads must be queryable, and the index must agree with a brute-force scan.
    const Eigen::Vector3d centre = catalog.stars()[0].unit;
    const auto found = catalog.queryCone(centre, 0.3, 99.0);
    std::size_t expected = 0;
    for (const auto& star : catalog.stars()) {
      ASSERT_OR_TRAP(std::abs(star.unit.norm() - 1.0) < 1e-12);
      expected += star.unit.dot(centre) >= std::cos(0.3);
    }
    ASSERT_OR_TRAP(found.size() == expected);
    const starcal::CameraModel camera{43.56, 0, 0, 0.015, 256, 256, 0, 0, 0};
    catalog.starsOnDetector(camera, {catalog.stars()[0].ra_deg, catalog.stars()[0].dec_deg, 0.0}, 99.0);
  } catch (const starcal::InputError&) {
  }
  std::remove(path.c_str());
  return 0;
}
