#pragma once
// Frames in memory and on disk (through OpenImageIO: PNG, TIFF, FITS, JPEG, ...).
#include <cstdint>
#include <string>
#include <vector>

namespace starcal {

// A single-channel frame in ADU (float holds every 16-bit value exactly).
struct Image {
  int width = 0;
  int height = 0;
  std::vector<float> pixels;  // row-major, y down
  float at(int x, int y) const { return pixels[static_cast<std::size_t>(y) * width + x]; }
};

struct LoadedImage {
  Image image;
  int bits = 0;        // bits per sample of the file's data type (8, 16, 32)
  int channels = 0;    // channels in the file (colour is reduced to luminance)
  double max_value = 0.0;  // largest representable value of the file's type, in ADU
};

// Largest frame that starcal will allocate (pixels); larger headers are refused before reading.
constexpr long long kMaxImagePixels = 400LL * 1000 * 1000;

// Integer files keep their counts as ADU (8-bit 0..255, 16-bit 0..65535); float files keep
// their values. RGB(A) becomes Rec. 709 luminance. Throws InputError naming the file.
LoadedImage loadImage(const std::string& path);

// Writes a 16-bit single-channel frame atomically; format from the extension (.png, .tif,
// .fits). FITS is written as 32-bit float because OpenImageIO's 16-bit FITS is lossy above 32767.
void writeImage16(const std::string& path, int width, int height, const std::vector<std::uint16_t>& pixels);
// Writes an 8-bit RGB image (for inspection views) atomically.
void writeImageRgb8(const std::string& path, int width, int height, const std::vector<std::uint8_t>& rgb);

}  // namespace starcal
