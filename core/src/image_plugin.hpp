#pragma once
// The image formats that starcal reads and writes through OpenImageIO (TIFF, FITS, JPEG and the
// rest; PNG is read and written by libpng in core) live in a plugin, libstarcal_image_io.so,
// opened the first time such a file is read or written. OpenImageIO brings some 250 shared
// libraries (FFmpeg, OpenVDB, DCMTK, ...), and loading them at start-up made every starcal
// command take half a second, whether it touched an image or not. Internal to core and the
// plugin; the plugin is built from the same sources, so the interface is versioned only to
// refuse a stale plugin file.
#include <cstdint>
#include <string>
#include <vector>

namespace starcal::plugin {

inline constexpr int kInterfaceVersion = 1;

struct SizeLimits {
  long long max_side_px = 0;
  long long max_pixels = 0;
  bool admits(long long width, long long height) const {
    return width <= max_side_px && height <= max_side_px && width * height <= max_pixels;
  }
  // Every reader's words for a header it refuses before allocating ("image", "a tile", ...).
  std::string refusal(const std::string& path, const std::string& what, long long width, long long height) const {
    return path + ": " + what + " of " + std::to_string(width) + "x" + std::to_string(height) +
           " pixels is larger than starcal accepts (" + std::to_string(max_side_px) + " px a side, " +
           std::to_string(max_pixels / 1000000) + " Mpx)";
  }
};

// Decoded samples, before starcal's conversion to ADU (image_io.cpp).
struct DecodedImage {
  int width = 0, height = 0, channels = 0;
  int bits = 0;             // bits per sample of the file's type (8, 16, 32)
  bool is_integer = true;   // integer samples, as opposed to half, float or double
  // Files of one grey channel (with or without alpha) of unsigned 8- or 16-bit samples: the grey
  // channel's counts as they are in the file.
  std::vector<std::uint16_t> grey_counts;
  // Every other file: its first min(channels, 3) channels as float, integer types normalised to
  // [0, 1] (value / (2^bits - 1)).
  std::vector<float> samples;
};

// Each returns "" on success, else a one-line message that names the file.
struct ImageFormats {
  std::string (*read)(const std::string& path, const SizeLimits& limits, DecodedImage& out);
  // A single-channel frame: 16-bit counts, or 32-bit float when `as_float` (FITS).
  std::string (*write_grey16)(const std::string& path, int width, int height, const std::uint16_t* pixels, bool as_float);
  std::string (*write_rgb8)(const std::string& path, int width, int height, const std::uint8_t* rgb);
};

// The plugin's one exported symbol.
inline constexpr const char* kEntryPoint = "starcal_image_formats";
using EntryPoint = const ImageFormats* (*)(int interface_version);

}  // namespace starcal::plugin
