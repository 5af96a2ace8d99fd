#pragma once
// Frames in memory and on disk: PNG, JPEG and TIFF through libpng, libjpeg and libtiff; FITS and
// the rest through OpenImageIO in a plugin loaded on first use.
#include <compare>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "starcal/image_date.hpp"

namespace starcal {

// A single-channel frame in ADU, row-major, y down.
template <class Pixel>
struct PixelImage {
  int width = 0;
  int height = 0;
  std::vector<Pixel> pixels;
  Pixel at(int x, int y) const { return pixels[static_cast<std::size_t>(y) * width + x]; }
};
// Any frame: float holds every 16-bit count exactly, and float files keep their values.
using Image = PixelImage<float>;
// The raw counts of an integer frame of up to 16 bits (rendered frames, 8/16-bit grey files):
// half the memory traffic of the float frame, which is what detection speed is bound by.
using Image16 = PixelImage<std::uint16_t>;

struct LoadedImage {
  Image image;
  int bits = 0;        // bits per sample of the file's data type (8, 16, 32)
  int channels = 0;    // channels in the file (colour is reduced to luminance)
  double max_value = 0.0;  // largest representable value of the file's type, in ADU
  // The same pixels as counts (empty otherwise): single-channel 8/16-bit files, and float files
  // whose values are all whole numbers in 0..65535 (FITS frames of ADC counts).
  Image16 counts;
  // When it was taken, from the file's EXIF DateTimeOriginal or FITS DATE-OBS (none: unknown).
  std::optional<ImageDate> date;
};

// A float frame whose every value is a whole number in 0..65535 (a FITS frame of ADC counts, as
// starcal and most camera software write them) is also its counts: the same values, exactly.
// Empty otherwise.
Image16 countsIfWhole(const Image& image);

// Largest frame that starcal will allocate (pixels); larger headers are refused before reading.
constexpr long long kMaxImagePixels = 400LL * 1000 * 1000;

// Integer files keep their counts as ADU (8-bit 0..255, 16-bit 0..65535); float files keep
// their values. RGB(A) becomes Rec. 709 luminance. Throws InputError naming the file.
LoadedImage loadImage(const std::string& path);

// An image's width and height, from its header where core reads the format (PNG, JPEG, TIFF)
// and from the whole image otherwise. Throws InputError as loadImage does.
struct ImageSize {
  int width_px = 0, height_px = 0;
  bool operator==(const ImageSize&) const = default;
  auto operator<=>(const ImageSize&) const = default;
};
ImageSize imageSize(const std::string& path);

// The level at which this image's pixels clip, read from the data: when several pixels share
// the top value (within 1 %, as JPEG blurs a flat top) that value; otherwise the top of the
// file's type (8/16-bit), or 0 (= never) for float data that shows no clipping.
double saturationLevelOf(const LoadedImage& image);

// Writes a 16-bit single-channel frame atomically; format from the extension (.png, .tif,
// .fits). FITS is written as 32-bit float because OpenImageIO's 16-bit FITS is lossy above 32767.
void writeImage16(const std::string& path, int width, int height, const std::vector<std::uint16_t>& pixels);
// Writes an 8-bit RGB image (for inspection views) atomically.
void writeImageRgb8(const std::string& path, int width, int height, const std::vector<std::uint8_t>& rgb);
// The same pixels as PNG bytes in memory (for a report's embedded image).
std::vector<unsigned char> encodePngRgb8(int width, int height, const std::vector<std::uint8_t>& rgb);

// Whether this process has loaded, or tried to load, the OpenImageIO plugin (libstarcal_image_io.so):
// for tests and diagnostics, e.g. that reading PNG, JPEG and TIFF never needs it.
bool imagePluginLoaded();

}  // namespace starcal
