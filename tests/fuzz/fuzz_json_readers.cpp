#include "fuzz_common.hpp"
#include "starcal/error.hpp"
#include "starcal/json_io.hpp"

// The first byte picks the reader: sensor, truth, spots or identification.
extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  const std::string path = scratchFile(data + 1, size - 1, ".json");
  try {
    switch (data[0] % 4) {
      case 0: starcal::loadSensor(path); break;
      case 1: starcal::loadTruth(path); break;
      case 2: starcal::loadSpots(path); break;
      default: starcal::loadIdentification(path); break;
    }
  } catch (const starcal::InputError&) {
  }
  std::remove(path.c_str());
  return 0;
}
