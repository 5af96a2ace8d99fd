#include <cmath>

#include "fuzz_common.hpp"
#include "starcal/catalog.hpp"
#include "starcal/error.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = scratchFile(data, size, ".csv");
  try {
    const starcal::StarCatalog catalog = starcal::StarCatalog::load(path);
    // Whatever loads must be queryable.
    catalog.queryCone(catalog.stars()[0].unit, 0.3, 99.0);
    const starcal::CameraModel camera{43.56, 0, 0, 0.015, 256, 256, 0, 0, 0};
    catalog.starsOnDetector(camera, {catalog.stars()[0].ra_deg, catalog.stars()[0].dec_deg, 0.0}, 99.0);
  } catch (const starcal::InputError&) {
  }
  std::remove(path.c_str());
  return 0;
}
