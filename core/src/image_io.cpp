#include "starcal/image_io.hpp"

#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "starcal/error.hpp"
#include "starcal/files.hpp"

namespace starcal {
namespace {

std::string lowerExtension(const std::string& path) {
  std::string extension = std::filesystem::path(path).extension().string();
  std::transform(extension.begin(), extension.end(), extension.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return extension;
}

std::string oiioError(const std::string& fallback) {
  std::string message = OIIO::geterror();
  if (message.empty()) return fallback;
  std::replace(message.begin(), message.end(), '\n', ' ');
  return message;
}

// A float frame whose every value is a whole number in 0..65535 (a FITS frame of ADC counts, as
// starcal and most camera software write them) is also its counts: the same values, exactly.
Image16 countsIfWhole(const Image& image) {
  for (float v : image.pixels) {
    if (!(v >= 0.0f && v <= 65535.0f) || v != std::floor(v)) return {};
  }
  Image16 counts{image.width, image.height, {}};
  counts.pixels.assign(image.pixels.begin(), image.pixels.end());
  return counts;
}

}  // namespace

LoadedImage loadImage(const std::string& path) {
  std::error_code error;
  if (!std::filesystem::exists(path, error)) throw InputError(path + ": no such file");
  if (std::filesystem::is_directory(path, error)) throw InputError(path + ": is a directory, not an image");
  if (std::filesystem::file_size(path, error) == 0) throw InputError(path + ": file is empty");
  auto input = OIIO::ImageInput::open(path);
  if (!input) throw InputError(path + ": cannot read image (" + oiioError("unknown format") + ")");
  const OIIO::ImageSpec spec = input->spec();
  const long long pixel_count = static_cast<long long>(spec.width) * spec.height;
  if (spec.width <= 0 || spec.height <= 0 || spec.nchannels <= 0) {
    throw InputError(path + ": image has no pixels");
  }
  if (spec.width > 50000 || spec.height > 50000 || pixel_count > kMaxImagePixels || spec.depth > 1) {
    throw InputError(path + ": image of " + std::to_string(spec.width) + "x" + std::to_string(spec.height) +
                     " pixels is larger than starcal accepts (50000 px a side, 400 Mpx)");
  }
  LoadedImage loaded;
  loaded.channels = spec.nchannels;
  loaded.bits = static_cast<int>(spec.format.size() * 8);
  const bool is_integer = spec.format.basetype != OIIO::TypeDesc::FLOAT &&
                          spec.format.basetype != OIIO::TypeDesc::DOUBLE &&
                          spec.format.basetype != OIIO::TypeDesc::HALF;
  // OpenImageIO normalises integer types to [0, 1] when converting to float; undo that.
  const double scale = is_integer ? std::ldexp(1.0, loaded.bits) - 1.0 : 1.0;
  loaded.max_value = is_integer ? scale : 0.0;
  const int colour_channels = std::min(spec.nchannels, 3);
  auto read_or_throw = [&](int channels, OIIO::TypeDesc type, void* data) {
    if (input->read_image(0, 0, 0, channels, type, data)) return;
    // The reader keeps its own error text; take it, or it outlives the reader.
    std::string message = input->geterror();
    std::replace(message.begin(), message.end(), '\n', ' ');
    throw InputError(path + ": truncated or corrupt image (" + (message.empty() ? oiioError("read failed") : message) + ")");
  };
  Image& image = loaded.image;
  image.width = spec.width;
  image.height = spec.height;
  image.pixels.resize(static_cast<std::size_t>(pixel_count));
  const bool unsigned_counts = spec.format.basetype == OIIO::TypeDesc::UINT8 || spec.format.basetype == OIIO::TypeDesc::UINT16;
  const bool grey_counts = unsigned_counts && (spec.nchannels == 1 || spec.nchannels == 2);
  if (grey_counts) {
    // Read as counts: exact, and the float frame follows from them without a second decode.
    Image16& counts = loaded.counts;
    counts.width = spec.width;
    counts.height = spec.height;
    std::vector<std::uint16_t> data(static_cast<std::size_t>(pixel_count) * spec.nchannels);
    read_or_throw(spec.nchannels, OIIO::TypeDesc::UINT16, data.data());
    input->close();
    counts.pixels.resize(static_cast<std::size_t>(pixel_count));
    // OpenImageIO widens 8-bit values to 16 bits by multiplying by 257; undo it.
    const unsigned divisor = loaded.bits == 8 ? 257u : 1u;
    for (long long i = 0; i < pixel_count; ++i) {
      const std::uint16_t value = static_cast<std::uint16_t>(data[static_cast<std::size_t>(i) * spec.nchannels] / divisor);
      counts.pixels[static_cast<std::size_t>(i)] = value;
      image.pixels[static_cast<std::size_t>(i)] = value;
    }
    return loaded;
  }
  std::vector<float> data(static_cast<std::size_t>(pixel_count) * colour_channels);
  read_or_throw(colour_channels, OIIO::TypeDesc::FLOAT, data.data());
  input->close();
  for (long long i = 0; i < pixel_count; ++i) {
    const float* px = &data[static_cast<std::size_t>(i) * colour_channels];
    double value = px[0];
    if (colour_channels == 3) value = 0.2126 * px[0] + 0.7152 * px[1] + 0.0722 * px[2];
    if (colour_channels == 2) value = px[0];  // grey + alpha
    if (!std::isfinite(value)) throw InputError(path + ": image holds NaN or infinite pixel values");
    image.pixels[static_cast<std::size_t>(i)] = static_cast<float>(value * scale);
  }
  if (!is_integer && spec.nchannels == 1) loaded.counts = countsIfWhole(image);
  return loaded;
}

double saturationLevelOf(const LoadedImage& loaded) {
  const auto& pixels = loaded.image.pixels;
  if (pixels.empty()) return loaded.max_value;
  const float top = *std::max_element(pixels.begin(), pixels.end());
  if (!(top > 0.0f)) return loaded.max_value;
  const float near_top = top * 0.99f;
  constexpr int kFlatTopPixels = 3;  // a star's peak is one pixel; a clipped core is several
  int count = 0;
  for (float v : pixels) {
    if (v >= near_top && ++count >= kFlatTopPixels) return std::floor(near_top);
  }
  return loaded.max_value;
}

void writeImage16(const std::string& path, int width, int height, const std::vector<std::uint16_t>& pixels) {
  const std::string extension = lowerExtension(path);
  const bool as_float = extension == ".fits" || extension == ".fit";
  writeAtomicallyWith(path, [&](const std::string& temporary) {
    auto output = OIIO::ImageOutput::create(temporary);
    if (!output) throw InputError(path + ": cannot write this image format (" + oiioError("unknown") + ")");
    OIIO::ImageSpec spec(width, height, 1, as_float ? OIIO::TypeDesc::FLOAT : OIIO::TypeDesc::UINT16);
    // Star frames are mostly flat noise: heavier zlib levels cost 4x the time for ~5 % smaller files.
    spec.attribute("png:compressionLevel", 1);
    if (!output->open(temporary, spec)) throw InputError(path + ": cannot create image (" + oiioError("open") + ")");
    bool ok = false;
    if (as_float) {
      std::vector<float> values(pixels.begin(), pixels.end());
      ok = output->write_image(OIIO::TypeDesc::FLOAT, values.data());
    } else {
      ok = output->write_image(OIIO::TypeDesc::UINT16, pixels.data());
    }
    ok = output->close() && ok;
    if (!ok) throw InputError(path + ": image write failed (" + oiioError("write") + ")");
  });
}

void writeImageRgb8(const std::string& path, int width, int height, const std::vector<std::uint8_t>& rgb) {
  writeAtomicallyWith(path, [&](const std::string& temporary) {
    auto output = OIIO::ImageOutput::create(temporary);
    if (!output) throw InputError(path + ": cannot write this image format");
    OIIO::ImageSpec spec(width, height, 3, OIIO::TypeDesc::UINT8);
    if (!output->open(temporary, spec)) throw InputError(path + ": cannot create image");
    bool ok = output->write_image(OIIO::TypeDesc::UINT8, rgb.data());
    ok = output->close() && ok;
    if (!ok) throw InputError(path + ": image write failed");
  });
}

std::vector<unsigned char> encodePngRgb8(int width, int height, const std::vector<std::uint8_t>& rgb) {
  std::vector<unsigned char> bytes;
  OIIO::Filesystem::IOVecOutput memory(bytes);
  auto output = OIIO::ImageOutput::create("memory.png");
  if (!output || !output->supports("ioproxy")) throw InputError("cannot encode PNG in memory");
  output->set_ioproxy(&memory);
  const OIIO::ImageSpec spec(width, height, 3, OIIO::TypeDesc::UINT8);
  bool ok = output->open("memory.png", spec) && output->write_image(OIIO::TypeDesc::UINT8, rgb.data());
  ok = output->close() && ok;
  if (!ok) throw InputError("cannot encode PNG in memory");
  return bytes;
}

}  // namespace starcal
