#include <cmath>

#include "fuzz_common.hpp"
#include "starcal/error.hpp"
#include "starcal/image_io.hpp"

// The first byte picks the container the bytes are read as.
extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  static const char* const extensions[] = {".png", ".tif", ".fits", ".jpg"};
  const std::string path = scratchFile(data + 1, size - 1, extensions[data[0] % 4]);
  try {
    const starcal::LoadedImage loaded = starcal::loadImage(path);
    ASSERT_OR_TRAP(loaded.image.width > 0 && loaded.image.height > 0);
    ASSERT_OR_TRAP(loaded.image.pixels.size() == static_cast<std::size_t>(loaded.image.width) * loaded.image.height);
    for (float v : loaded.image.pixels) ASSERT_OR_TRAP(std::isfinite(v));
    // Counts, when given, are the same pixels (what the 16-bit detection path relies on).
    if (!loaded.counts.pixels.empty()) {
      ASSERT_OR_TRAP(loaded.counts.width == loaded.image.width && loaded.counts.height == loaded.image.height);
      ASSERT_OR_TRAP(loaded.counts.pixels.size() == loaded.image.pixels.size());
      for (std::size_t i = 0; i < loaded.counts.pixels.size(); ++i) {
        ASSERT_OR_TRAP(static_cast<float>(loaded.counts.pixels[i]) == loaded.image.pixels[i]);
      }
    }
  } catch (const starcal::InputError&) {
  }
  std::remove(path.c_str());
  return 0;
}
