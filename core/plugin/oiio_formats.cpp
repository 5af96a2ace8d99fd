// libstarcal_image_io.so: every image format but PNG, through OpenImageIO (see image_plugin.hpp).
#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <string>
#include <vector>

#include "../src/image_plugin.hpp"

namespace starcal::plugin {
namespace {

// The first line: a reader records one line per failed strip or scanline, and the first one
// names the problem.
std::string oneLine(std::string message, const std::string& fallback) {
  message.erase(std::min(message.find('\n'), message.size()));
  return message.empty() ? fallback : message;
}

std::string globalError(const std::string& fallback) { return oneLine(OIIO::geterror(), fallback); }

bool isUnsignedCount(OIIO::TypeDesc type) {
  return type.basetype == OIIO::TypeDesc::UINT8 || type.basetype == OIIO::TypeDesc::UINT16;
}

bool isFloating(OIIO::TypeDesc type) {
  return type.basetype == OIIO::TypeDesc::FLOAT || type.basetype == OIIO::TypeDesc::DOUBLE ||
         type.basetype == OIIO::TypeDesc::HALF;
}

std::string read(const std::string& path, const SizeLimits& limits, DecodedImage& out) {
  // Colour as stored: an alpha channel says nothing about the light the pixel measured, so it
  // must not scale it (OpenImageIO would multiply by alpha by default).
  OIIO::ImageSpec config;
  config.attribute("oiio:UnassociatedAlpha", 1);
  auto input = OIIO::ImageInput::open(path, &config);
  if (!input) return path + ": cannot read image (" + globalError("unknown format") + ")";
  const OIIO::ImageSpec spec = input->spec();
  if (spec.width <= 0 || spec.height <= 0 || spec.nchannels <= 0) return path + ": image has no pixels";
  if (!limits.admits(spec.width, spec.height) || spec.depth > 1) return limits.refusal(path, "image", spec.width, spec.height);
  const long long pixel_count = static_cast<long long>(spec.width) * spec.height;
  out.width = spec.width;
  out.height = spec.height;
  out.channels = spec.nchannels;
  out.bits = static_cast<int>(spec.format.size() * 8);
  out.is_integer = !isFloating(spec.format);
  auto read_all = [&](int channels, OIIO::TypeDesc type, void* data) -> std::string {
    // read_image succeeds on a truncated or damaged JPEG (libjpeg only warns, "Premature end of
    // JPEG file", and fills the rest with grey) and on a TIFF whose strips are cut short (left
    // black); OpenImageIO records both as the reader's errors. Whatever it recorded refuses the file.
    const bool read = input->read_image(0, 0, 0, channels, type, data);
    if (read && !input->has_error()) return "";
    // The reader keeps its own error text; take it, or it outlives the reader.
    return path + ": truncated or corrupt image (" + oneLine(input->geterror(), globalError("read failed")) + ")";
  };
  std::string error;
  if (isUnsignedCount(spec.format) && (spec.nchannels == 1 || spec.nchannels == 2)) {
    // Only the grey channel, read straight into the counts.
    out.grey_counts.resize(static_cast<std::size_t>(pixel_count));
    error = read_all(1, OIIO::TypeDesc::UINT16, out.grey_counts.data());
    // OpenImageIO widens 8-bit values to 16 bits by multiplying by 257; undo it.
    if (out.bits == 8) {
      for (auto& count : out.grey_counts) count = static_cast<std::uint16_t>(count / 257u);
    }
  } else {
    const int colour_channels = std::min(spec.nchannels, 3);
    out.samples.resize(static_cast<std::size_t>(pixel_count) * colour_channels);
    error = read_all(colour_channels, OIIO::TypeDesc::FLOAT, out.samples.data());
  }
  input->close();
  return error;
}

std::string writeImage(const std::string& path, const OIIO::ImageSpec& spec, OIIO::TypeDesc type, const void* data) {
  auto output = OIIO::ImageOutput::create(path);
  if (!output) return path + ": cannot write this image format (" + globalError("unknown") + ")";
  if (!output->open(path, spec)) return path + ": cannot create image (" + oneLine(output->geterror(), globalError("open")) + ")";
  bool ok = output->write_image(type, data);
  ok = output->close() && ok;
  if (!ok) return path + ": image write failed (" + oneLine(output->geterror(), globalError("write")) + ")";
  return "";
}

std::string writeGrey16(const std::string& path, int width, int height, const std::uint16_t* pixels, bool as_float) {
  if (!as_float) {
    // TIFF frames uncompressed: OpenImageIO deflates them by default, 10x slower than the write.
    OIIO::ImageSpec spec(width, height, 1, OIIO::TypeDesc::UINT16);
    spec.attribute("compression", "none");
    return writeImage(path, spec, OIIO::TypeDesc::UINT16, pixels);
  }
  const std::vector<float> values(pixels, pixels + static_cast<std::size_t>(width) * height);
  return writeImage(path, OIIO::ImageSpec(width, height, 1, OIIO::TypeDesc::FLOAT), OIIO::TypeDesc::FLOAT, values.data());
}

std::string writeRgb8(const std::string& path, int width, int height, const std::uint8_t* rgb) {
  return writeImage(path, OIIO::ImageSpec(width, height, 3, OIIO::TypeDesc::UINT8), OIIO::TypeDesc::UINT8, rgb);
}

const ImageFormats kFormats{read, writeGrey16, writeRgb8};

}  // namespace
}  // namespace starcal::plugin

extern "C" __attribute__((visibility("default"))) const starcal::plugin::ImageFormats* starcal_image_formats(int interface_version) {
  return interface_version == starcal::plugin::kInterfaceVersion ? &starcal::plugin::kFormats : nullptr;
}
