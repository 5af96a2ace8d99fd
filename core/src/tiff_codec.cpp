#include "tiff_codec.hpp"

#include <tiffio.h>

#include <algorithm>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <vector>

#if TIFFLIB_VERSION < 20221213
#error "starcal needs libtiff 4.5 or later (TIFFOpenExt, per-file error handlers)"
#endif

namespace starcal::tiff {
namespace {

// libtiff's messages about one file go to that file's handlers (TIFFOpenExt), never to stderr
// and never to the process-wide handlers, which OpenImageIO's TIFF reader in the plugin sets for
// itself. The first error is the reason a read failed; warnings (an unknown tag, a missing
// photometric tag) say nothing about the pixels and are dropped.
struct OpenFile {
  TIFF* tiff = nullptr;
  std::string first_error;
  OpenFile() = default;
  OpenFile(const OpenFile&) = delete;  // libtiff holds a pointer to it
  OpenFile& operator=(const OpenFile&) = delete;
  ~OpenFile() {
    if (tiff) TIFFClose(tiff);
  }
};

int keepFirstError(TIFF*, void* user_data, const char* module, const char* format, va_list arguments) {
  auto& file = *static_cast<OpenFile*>(user_data);
  if (file.first_error.empty()) {
    char text[512];
    std::vsnprintf(text, sizeof text, format, arguments);
    file.first_error = *text ? text : (module ? module : "libtiff error");
  }
  return 1;  // handled: libtiff calls no other handler
}

int dropWarning(TIFF*, void*, const char*, const char*, va_list) { return 1; }

// "rm" reads without mapping the file into memory, so that a file cut short while it is being
// read fails a read instead of raising SIGBUS. "w" writes a new file in the host's byte order.
bool open(OpenFile& file, const std::string& path, const char* mode) {
  TIFFOpenOptions* options = TIFFOpenOptionsAlloc();
  if (!options) return false;
  TIFFOpenOptionsSetErrorHandlerExtR(options, keepFirstError, &file);
  TIFFOpenOptionsSetWarningHandlerExtR(options, dropWarning, &file);
  file.tiff = TIFFOpenExt(path.c_str(), mode, options);
  TIFFOpenOptionsFree(options);
  return file.tiff != nullptr;
}

// The fields that decide how the first image's samples are stored.
struct Layout {
  std::uint32_t width = 0, height = 0, depth = 1;
  std::uint16_t channels = 1, bits = 1, sample_format = SAMPLEFORMAT_UINT;
  std::uint16_t photometric = PHOTOMETRIC_MINISBLACK, planar = PLANARCONFIG_CONTIG, compression = COMPRESSION_NONE;
  bool tiled = false;
  std::uint32_t tile_width = 0, tile_height = 0, rows_per_strip = 0;
  std::size_t sampleBytes() const { return bits / 8u; }
  std::size_t pixelBytes() const { return sampleBytes() * channels; }
};

Layout layoutOf(TIFF* tiff) {
  Layout layout;
  TIFFGetField(tiff, TIFFTAG_IMAGEWIDTH, &layout.width);
  TIFFGetField(tiff, TIFFTAG_IMAGELENGTH, &layout.height);
  TIFFGetFieldDefaulted(tiff, TIFFTAG_IMAGEDEPTH, &layout.depth);
  TIFFGetFieldDefaulted(tiff, TIFFTAG_SAMPLESPERPIXEL, &layout.channels);
  TIFFGetFieldDefaulted(tiff, TIFFTAG_BITSPERSAMPLE, &layout.bits);
  TIFFGetFieldDefaulted(tiff, TIFFTAG_SAMPLEFORMAT, &layout.sample_format);
  // OpenImageIO's reading when the tag is missing.
  layout.photometric = layout.channels == 1 ? PHOTOMETRIC_MINISBLACK : PHOTOMETRIC_RGB;
  TIFFGetField(tiff, TIFFTAG_PHOTOMETRIC, &layout.photometric);
  TIFFGetFieldDefaulted(tiff, TIFFTAG_PLANARCONFIG, &layout.planar);
  TIFFGetFieldDefaulted(tiff, TIFFTAG_COMPRESSION, &layout.compression);
  layout.tiled = TIFFIsTiled(tiff) != 0;
  if (layout.tiled) {
    TIFFGetField(tiff, TIFFTAG_TILEWIDTH, &layout.tile_width);
    TIFFGetField(tiff, TIFFTAG_TILELENGTH, &layout.tile_height);
  } else {
    TIFFGetFieldDefaulted(tiff, TIFFTAG_ROWSPERSTRIP, &layout.rows_per_strip);
  }
  return layout;
}

// The layouts that cameras and starcal write, whose samples OpenImageIO hands on as stored (no
// palette, no inversion of min-is-white, no colour conversion, no bit unpacking). JPEG inside
// TIFF goes to the plugin with the rest: OpenImageIO reads some of it through libtiff's RGBA
// interface.
bool decodedHere(const Layout& layout) {
  const bool counts = layout.sample_format == SAMPLEFORMAT_UINT && (layout.bits == 8 || layout.bits == 16);
  const bool floats = layout.sample_format == SAMPLEFORMAT_IEEEFP && layout.bits == 32;
  const bool plain_colour = layout.photometric == PHOTOMETRIC_MINISBLACK || layout.photometric == PHOTOMETRIC_RGB;
  const bool interleaved = layout.planar == PLANARCONFIG_CONTIG || layout.channels == 1;
  const bool jpeg = layout.compression == COMPRESSION_JPEG || layout.compression == COMPRESSION_OJPEG;
  return (counts || floats) && plain_colour && interleaved && !jpeg && layout.depth == 1 && layout.channels >= 1;
}

// Every strip into `target`, rows of width * channels samples. False when one cannot be read
// whole (cut short or damaged): libtiff would leave its rows as they were.
bool readStrips(TIFF* tiff, const Layout& layout, unsigned char* target) {
  if (layout.rows_per_strip == 0) return false;
  const std::uint32_t rows_per_strip = std::min(layout.rows_per_strip, layout.height);
  const std::size_t row_bytes = layout.width * layout.pixelBytes();
  if (static_cast<std::size_t>(TIFFScanlineSize64(tiff)) != row_bytes) return false;
  for (std::uint32_t first_row = 0; first_row < layout.height; first_row += rows_per_strip) {
    const std::uint32_t rows = std::min(rows_per_strip, layout.height - first_row);
    const auto bytes = static_cast<tmsize_t>(rows * row_bytes);
    const tstrip_t strip = TIFFComputeStrip(tiff, first_row, 0);
    if (TIFFReadEncodedStrip(tiff, strip, target + first_row * row_bytes, bytes) != bytes) return false;
  }
  return true;
}

// Every tile, its part inside the image copied into `target`. False as for strips.
bool readTiles(TIFF* tiff, const Layout& layout, unsigned char* target) {
  if (layout.tile_width == 0 || layout.tile_height == 0) return false;
  const std::size_t pixel_bytes = layout.pixelBytes();
  const std::size_t tile_row_bytes = layout.tile_width * pixel_bytes;
  const std::size_t tile_bytes = tile_row_bytes * layout.tile_height;
  if (static_cast<std::size_t>(TIFFTileSize64(tiff)) != tile_bytes) return false;
  std::vector<unsigned char> tile(tile_bytes);
  const auto tile_size = static_cast<tmsize_t>(tile_bytes);
  for (std::uint32_t y = 0; y < layout.height; y += layout.tile_height) {
    for (std::uint32_t x = 0; x < layout.width; x += layout.tile_width) {
      if (TIFFReadEncodedTile(tiff, TIFFComputeTile(tiff, x, y, 0, 0), tile.data(), tile_size) != tile_size) return false;
      const std::size_t copied_bytes = std::min(layout.tile_width, layout.width - x) * pixel_bytes;
      const std::uint32_t rows = std::min(layout.tile_height, layout.height - y);
      for (std::uint32_t row = 0; row < rows; ++row) {
        unsigned char* image_row = target + ((std::size_t(y) + row) * layout.width + x) * pixel_bytes;
        std::memcpy(image_row, tile.data() + row * tile_row_bytes, copied_bytes);
      }
    }
  }
  return true;
}

// The sample at `index` of the decoded bytes: a count, or a float with integer types
// normalised to [0, 1] (value / (2^bits - 1), the same float to the bit as OpenImageIO's).
unsigned countAt(const unsigned char* bytes, std::size_t index, int bits) {
  if (bits == 8) return bytes[index];
  std::uint16_t count;
  std::memcpy(&count, bytes + 2 * index, 2);
  return count;
}

float floatAt(const unsigned char* bytes, std::size_t index, int bits) {
  if (bits == 8) return static_cast<float>(bytes[index]) * (1.0f / 255.0f);
  if (bits == 16) return static_cast<float>(countAt(bytes, index, bits)) * (1.0f / 65535.0f);
  float value;
  std::memcpy(&value, bytes + 4 * index, 4);
  return value;
}

// Sets out's shape and returns where the decoded samples go: straight into the counts or floats
// when the file holds one channel of 16-bit counts or of floats (what starcal and most cameras
// write), else into `buffer`, which fromBuffer converts.
unsigned char* prepare(const Layout& layout, plugin::DecodedImage& out, std::vector<unsigned char>& buffer) {
  out = {};
  out.width = static_cast<int>(layout.width);
  out.height = static_cast<int>(layout.height);
  out.channels = layout.channels;
  out.bits = layout.bits;
  out.is_integer = layout.sample_format == SAMPLEFORMAT_UINT;
  const std::size_t pixels = std::size_t(layout.width) * layout.height;
  if (layout.channels == 1 && layout.bits == 16) {
    out.grey_counts.resize(pixels);
    return reinterpret_cast<unsigned char*>(out.grey_counts.data());
  }
  if (layout.channels == 1 && !out.is_integer) {
    out.samples.resize(pixels);
    return reinterpret_cast<unsigned char*>(out.samples.data());
  }
  buffer.resize(pixels * layout.pixelBytes());
  return buffer.data();
}

// As the plugin gives them (image_plugin.hpp): the grey channel's counts, or the first
// min(channels, 3) channels as float.
void fromBuffer(const std::vector<unsigned char>& buffer, const Layout& layout, plugin::DecodedImage& out) {
  if (buffer.empty()) return;  // decoded in place
  const std::size_t pixels = std::size_t(layout.width) * layout.height;
  const std::size_t channels = layout.channels;
  if (out.is_integer && channels <= 2) {
    out.grey_counts.resize(pixels);
    for (std::size_t i = 0; i < pixels; ++i) {
      out.grey_counts[i] = static_cast<std::uint16_t>(countAt(buffer.data(), i * channels, layout.bits));
    }
    return;
  }
  const std::size_t kept = std::min<std::size_t>(channels, 3);
  out.samples.resize(pixels * kept);
  for (std::size_t i = 0; i < pixels; ++i) {
    for (std::size_t c = 0; c < kept; ++c) out.samples[i * kept + c] = floatAt(buffer.data(), i * channels + c, layout.bits);
  }
}

// The refusal of a file whose header claims more than starcal allocates, or "".
std::string sizeRefusal(const std::string& path, const Layout& layout, const plugin::SizeLimits& limits) {
  if (!limits.admits(layout.width, layout.height)) return limits.refusal(path, "image", layout.width, layout.height);
  // A tile is allocated whole, however small the image.
  if (layout.tiled && !limits.admits(layout.tile_width, layout.tile_height)) {
    return limits.refusal(path, "a tile", layout.tile_width, layout.tile_height);
  }
  return "";
}

}  // namespace

bool isTiffStart(const unsigned char* start, std::size_t size) {
  return size >= 4 && (std::memcmp(start, "II*\0", 4) == 0 || std::memcmp(start, "MM\0*", 4) == 0);
}

std::optional<std::pair<int, int>> size(const std::string& path) {
  OpenFile file;
  if (!open(file, path, "rm")) return std::nullopt;
  std::uint32_t width = 0, height = 0;
  if (!TIFFGetField(file.tiff, TIFFTAG_IMAGEWIDTH, &width) || !TIFFGetField(file.tiff, TIFFTAG_IMAGELENGTH, &height)) return std::nullopt;
  return std::pair{static_cast<int>(width), static_cast<int>(height)};
}

std::optional<std::string> read(const std::string& path, const plugin::SizeLimits& limits, plugin::DecodedImage& out) {
  OpenFile file;
  const auto corrupt = [&](const char* otherwise) {
    return path + ": truncated or corrupt image (" + (file.first_error.empty() ? otherwise : file.first_error) + ")";
  };
  if (!open(file, path, "rm")) return corrupt("libtiff cannot open it");
  const Layout layout = layoutOf(file.tiff);
  if (!decodedHere(layout)) return std::nullopt;
  if (layout.width == 0 || layout.height == 0) return path + ": image has no pixels";
  if (std::string refusal = sizeRefusal(path, layout, limits); !refusal.empty()) return refusal;
  std::vector<unsigned char> buffer;
  unsigned char* target = prepare(layout, out, buffer);
  const bool whole = layout.tiled ? readTiles(file.tiff, layout, target) : readStrips(file.tiff, layout, target);
  // An error that libtiff reported on a read it still counted as whole refuses the file too.
  if (!whole || !file.first_error.empty()) {
    out = {};
    return corrupt("a strip or tile cannot be read");
  }
  fromBuffer(buffer, layout, out);
  return "";
}

std::string writeGrey16(const std::string& path, int width, int height, const std::uint16_t* pixels) {
  OpenFile file;
  const auto failed = [&](const char* otherwise) {
    return path + ": image write failed (" + (file.first_error.empty() ? otherwise : file.first_error) + ")";
  };
  if (!open(file, path, "w")) return failed("libtiff cannot create it");
  // The tags OpenImageIO wrote, less its DateTime (a frame rendered twice is the same file).
  constexpr std::uint32_t kRowsPerStrip = 32;
  TIFFSetField(file.tiff, TIFFTAG_IMAGEWIDTH, static_cast<std::uint32_t>(width));
  TIFFSetField(file.tiff, TIFFTAG_IMAGELENGTH, static_cast<std::uint32_t>(height));
  TIFFSetField(file.tiff, TIFFTAG_SAMPLESPERPIXEL, 1);
  TIFFSetField(file.tiff, TIFFTAG_BITSPERSAMPLE, 16);
  TIFFSetField(file.tiff, TIFFTAG_SAMPLEFORMAT, SAMPLEFORMAT_UINT);
  TIFFSetField(file.tiff, TIFFTAG_PHOTOMETRIC, PHOTOMETRIC_MINISBLACK);
  TIFFSetField(file.tiff, TIFFTAG_PLANARCONFIG, PLANARCONFIG_CONTIG);
  TIFFSetField(file.tiff, TIFFTAG_ORIENTATION, ORIENTATION_TOPLEFT);
  TIFFSetField(file.tiff, TIFFTAG_COMPRESSION, COMPRESSION_NONE);
  TIFFSetField(file.tiff, TIFFTAG_ROWSPERSTRIP, kRowsPerStrip);
  const std::size_t row_values = static_cast<std::size_t>(width);
  // libtiff's write calls take a buffer they may change (byte swapping), so each strip is copied.
  std::vector<std::uint16_t> strip(row_values * kRowsPerStrip);
  for (std::uint32_t first_row = 0; first_row < static_cast<std::uint32_t>(height); first_row += kRowsPerStrip) {
    const std::size_t values = row_values * std::min<std::uint32_t>(kRowsPerStrip, height - first_row);
    std::copy_n(pixels + first_row * row_values, values, strip.begin());
    const auto bytes = static_cast<tmsize_t>(2 * values);
    if (TIFFWriteEncodedStrip(file.tiff, first_row / kRowsPerStrip, strip.data(), bytes) != bytes) {
      return failed("a strip was not written");
    }
  }
  const bool closed = TIFFFlush(file.tiff) == 1;
  TIFFClose(file.tiff);
  file.tiff = nullptr;
  if (!closed || !file.first_error.empty()) return failed("the directory was not written");
  return "";
}

}  // namespace starcal::tiff
