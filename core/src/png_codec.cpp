#include "png_codec.hpp"

#include <png.h>
#include <zlib.h>

#include <cerrno>
#include <csetjmp>
#include <cstdio>
#include <cstring>
#include <memory>

#include "starcal/files.hpp"

namespace starcal::png {
namespace {

// libpng reports errors by longjmp. Everything that must survive one lives in this heap object,
// reached through a pointer that is set before setjmp and never changed after it.
struct Codec {
  std::FILE* file = nullptr;
  png_structp png = nullptr;
  png_infop info = nullptr;
  bool reading = true;
  std::string error;
  std::vector<unsigned char> bytes;  // decoded rows, or the encoded file
  std::vector<png_bytep> rows;
  std::vector<std::uint16_t> counts;  // the decoded rows of a 16-bit grey file
  ~Codec() {
    if (png) {
      if (reading) {
        png_destroy_read_struct(&png, info ? &info : nullptr, nullptr);
      } else {
        png_destroy_write_struct(&png, info ? &info : nullptr);
      }
    }
    if (file) std::fclose(file);
  }
};

[[noreturn]] void onError(png_structp png, png_const_charp message) {
  static_cast<Codec*>(png_get_error_ptr(png))->error = message ? message : "libpng error";
  std::longjmp(png_jmpbuf(png), 1);
}

void onWarning(png_structp, png_const_charp) {}  // e.g. a bad sRGB profile: the pixels are fine

void appendBytes(png_structp png, png_bytep data, png_size_t length) {
  auto* codec = static_cast<Codec*>(png_get_io_ptr(png));
  codec->bytes.insert(codec->bytes.end(), data, data + length);
}

void flushNothing(png_structp) {}

// After png_read_info: the transforms that make every file 8 or 16 bits a sample, as many
// channels as it says (grey, grey + alpha, RGB, RGBA), in host byte order.
void expandToWholeSamples(png_structp png, png_infop info) {
  const int colour_type = png_get_color_type(png, info);
  if (colour_type == PNG_COLOR_TYPE_PALETTE) png_set_palette_to_rgb(png);
  if (colour_type == PNG_COLOR_TYPE_GRAY && png_get_bit_depth(png, info) < 8) png_set_expand_gray_1_2_4_to_8(png);
  if (png_get_valid(png, info, PNG_INFO_tRNS)) png_set_tRNS_to_alpha(png);
  if (png_get_bit_depth(png, info) == 16) png_set_swap(png);
  png_set_interlace_handling(png);
  png_read_update_info(png, info);
}

// Grey counts as they are, or the first three channels normalised to [0, 1] as float (the
// same values, to the bit, as OpenImageIO gives for the same file).
void toDecoded(const Codec& codec, int width, int height, int channels, int bits, plugin::DecodedImage& out) {
  out.width = width;
  out.height = height;
  out.channels = channels;
  out.bits = bits;
  out.is_integer = true;
  const std::size_t pixels = static_cast<std::size_t>(width) * height;
  auto sample = [&](std::size_t pixel, int channel) -> unsigned {
    const std::size_t index = pixel * channels + channel;
    if (bits == 8) return codec.bytes[index];
    std::uint16_t value;
    std::memcpy(&value, codec.bytes.data() + 2 * index, 2);
    return value;
  };
  if (channels <= 2) {
    out.grey_counts.resize(pixels);
    for (std::size_t i = 0; i < pixels; ++i) out.grey_counts[i] = static_cast<std::uint16_t>(sample(i, 0));
    return;
  }
  const float scale = 1.0f / (bits == 8 ? 255.0f : 65535.0f);
  out.samples.resize(pixels * 3);
  for (std::size_t i = 0; i < pixels; ++i) {
    for (int c = 0; c < 3; ++c) out.samples[i * 3 + c] = static_cast<float>(sample(i, c)) * scale;
  }
}

}  // namespace

bool isPngStart(const unsigned char* start, std::size_t size) { return size >= 8 && png_sig_cmp(start, 0, 8) == 0; }

// The IHDR chunk is the first after the signature (PNG spec 5.2-5.3): width and height are its
// first 8 bytes, big-endian, at offset 16.
std::optional<std::pair<int, int>> size(const std::string& path) {
  unsigned char header[24];
  std::FILE* file = std::fopen(path.c_str(), "rb");
  if (!file) return std::nullopt;
  const std::size_t got = std::fread(header, 1, sizeof header, file);
  std::fclose(file);
  if (got != sizeof header || !isPngStart(header, got) || std::memcmp(header + 12, "IHDR", 4) != 0) return std::nullopt;
  const auto bigEndian = [&](int at) {
    return (std::uint32_t{header[at]} << 24) | (std::uint32_t{header[at + 1]} << 16) | (std::uint32_t{header[at + 2]} << 8) | header[at + 3];
  };
  const std::uint32_t width = bigEndian(16), height = bigEndian(20);
  if (width == 0 || height == 0 || width > 0x7fffffffu || height > 0x7fffffffu) return std::nullopt;
  return std::pair{static_cast<int>(width), static_cast<int>(height)};
}

std::string read(const std::string& path, const plugin::SizeLimits& limits, plugin::DecodedImage& out) {
  const auto codec = std::make_unique<Codec>();
  codec->file = std::fopen(path.c_str(), "rb");
  if (!codec->file) return path + ": cannot open file (" + errnoInWords(errno) + ")";
  codec->png = png_create_read_struct(PNG_LIBPNG_VER_STRING, codec.get(), onError, onWarning);
  if (codec->png) codec->info = png_create_info_struct(codec->png);
  if (!codec->png || !codec->info) return path + ": cannot read image (out of memory)";
  if (setjmp(png_jmpbuf(codec->png))) return path + ": truncated or corrupt image (" + codec->error + ")";
  png_init_io(codec->png, codec->file);
  png_read_info(codec->png, codec->info);
  const long long width = png_get_image_width(codec->png, codec->info);
  const long long height = png_get_image_height(codec->png, codec->info);
  if (!limits.admits(width, height)) return limits.refusal(path, "image", width, height);
  expandToWholeSamples(codec->png, codec->info);
  const int channels = png_get_channels(codec->png, codec->info);
  const int bits = png_get_bit_depth(codec->png, codec->info);
  const std::size_t row_bytes = png_get_rowbytes(codec->png, codec->info);
  // A 16-bit grey file, what starcal writes, is decoded straight into its counts.
  const bool straight_to_counts = channels == 1 && bits == 16;
  unsigned char* target = nullptr;
  if (straight_to_counts) {
    codec->counts.resize(static_cast<std::size_t>(width) * static_cast<std::size_t>(height));
    target = reinterpret_cast<unsigned char*>(codec->counts.data());
  } else {
    codec->bytes.resize(row_bytes * static_cast<std::size_t>(height));
    target = codec->bytes.data();
  }
  codec->rows.resize(static_cast<std::size_t>(height));
  for (std::size_t y = 0; y < codec->rows.size(); ++y) codec->rows[y] = target + y * row_bytes;
  png_read_image(codec->png, codec->rows.data());
  png_read_end(codec->png, nullptr);
  if (straight_to_counts) {
    out = {static_cast<int>(width), static_cast<int>(height), 1, 16, true, std::move(codec->counts), {}};
  } else {
    toDecoded(*codec, static_cast<int>(width), static_cast<int>(height), channels, bits, out);
  }
  return "";
}

namespace {

std::vector<unsigned char> encode(int width, int height, int colour_type, int bits, const unsigned char* data, std::size_t row_bytes,
                                  bool fast_noise) {
  const auto codec = std::make_unique<Codec>();
  codec->reading = false;
  codec->png = png_create_write_struct(PNG_LIBPNG_VER_STRING, codec.get(), onError, onWarning);
  if (codec->png) codec->info = png_create_info_struct(codec->png);
  if (!codec->png || !codec->info) return {};
  if (setjmp(png_jmpbuf(codec->png))) return {};
  png_set_write_fn(codec->png, codec.get(), appendBytes, flushNothing);
  png_set_IHDR(codec->png, codec->info, width, height, bits, colour_type, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT,
               PNG_FILTER_TYPE_DEFAULT);
  if (fast_noise) {
    png_set_compression_strategy(codec->png, Z_HUFFMAN_ONLY);
    png_set_filter(codec->png, PNG_FILTER_TYPE_BASE, PNG_FILTER_NONE);
  } else {
    png_set_compression_level(codec->png, 6);
  }
  png_write_info(codec->png, codec->info);
  if (bits == 16) png_set_swap(codec->png);
  for (int y = 0; y < height; ++y) png_write_row(codec->png, data + static_cast<std::size_t>(y) * row_bytes);
  png_write_end(codec->png, nullptr);
  return std::move(codec->bytes);
}

}  // namespace

std::vector<unsigned char> encodeGrey16(int width, int height, const std::uint16_t* pixels) {
  return encode(width, height, PNG_COLOR_TYPE_GRAY, 16, reinterpret_cast<const unsigned char*>(pixels), 2 * static_cast<std::size_t>(width),
                true);
}

std::vector<unsigned char> encodeRgb8(int width, int height, const std::uint8_t* rgb) {
  return encode(width, height, PNG_COLOR_TYPE_RGB, 8, rgb, 3 * static_cast<std::size_t>(width), false);
}

}  // namespace starcal::png
