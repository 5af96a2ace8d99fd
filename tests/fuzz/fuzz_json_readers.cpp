#include "fuzz_common.hpp"
#include "starcal/error.hpp"
#include "starcal/json_io.hpp"

// The first byte picks the reader: sensor, truth, spots or identification.
extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  const std::string path = scratchFile(data + 1, size - 1, ".json");
  // Whatever a reader accepts, it must write back as JSON that it reads again to the same value.
  auto round_trips = [&](auto load, auto parse) {
    const auto value = load(path);
    const starcal::Json written = starcal::toJson(value);
    ASSERT_OR_TRAP(starcal::toJson(parse(written, path)).dump() == written.dump());
  };
  try {
    switch (data[0] % 4) {
      case 0: round_trips(starcal::loadSensor, starcal::sensorFromJson); break;
      case 1: round_trips(starcal::loadTruth, starcal::truthFromJson); break;
      case 2: round_trips(starcal::loadSpots, starcal::spotListFromJson); break;
      default: round_trips(starcal::loadIdentification, starcal::identificationFromJson); break;
    }
  } catch (const starcal::InputError&) {
  }
  std::remove(path.c_str());
  return 0;
}
