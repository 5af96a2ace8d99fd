#include "starcal/image_io.hpp"

#include <dlfcn.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <filesystem>
#include <mutex>
#include <optional>

#include "fits_header.hpp"
#include "image_plugin.hpp"
#include "jpeg_codec.hpp"
#include "png_codec.hpp"
#include "starcal/error.hpp"
#include "starcal/files.hpp"
#include "tiff_codec.hpp"

namespace starcal {
namespace {

std::string directoryOfExecutable() {
  std::error_code error;
  const auto executable = std::filesystem::read_symlink("/proc/self/exe", error);
  return error ? std::string() : executable.parent_path().string();
}

// Where the plugin may be: $STARCAL_IMAGE_PLUGIN alone when set, else beside the executable or
// where the build put it.
std::vector<std::string> pluginCandidates() {
  if (const char* chosen = std::getenv("STARCAL_IMAGE_PLUGIN"); chosen && *chosen) return {chosen};
  std::vector<std::string> candidates;
  const std::string beside = directoryOfExecutable();
  if (!beside.empty()) candidates.push_back(beside + "/" STARCAL_IMAGE_PLUGIN_NAME);
  candidates.push_back(STARCAL_IMAGE_PLUGIN_BUILT);
  return candidates;
}

// The plugin, opened once per process on first use and never closed (its libraries register
// themselves globally). A failure is kept and reported with every file that needed it.
struct LoadedPlugin {
  const plugin::ImageFormats* formats = nullptr;
  std::string failure;
};

LoadedPlugin openPlugin() {
  std::string tried;
  for (const std::string& candidate : pluginCandidates()) {
    std::error_code error;
    if (!std::filesystem::exists(candidate, error)) {
      tried += (tried.empty() ? "" : ", ") + candidate;
      continue;
    }
    void* handle = ::dlopen(candidate.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (!handle) return {nullptr, "the image plugin " + candidate + " does not load (" + ::dlerror() + ")"};
    const auto entry = reinterpret_cast<plugin::EntryPoint>(::dlsym(handle, plugin::kEntryPoint));
    const plugin::ImageFormats* formats = entry ? entry(plugin::kInterfaceVersion) : nullptr;
    if (!formats) return {nullptr, "the image plugin " + candidate + " is from another starcal version"};
    return {formats, ""};
  }
  return {nullptr, "the image plugin " STARCAL_IMAGE_PLUGIN_NAME " was not found (looked for " + tried + ")"};
}

std::atomic<bool> plugin_needed{false};  // for imagePluginLoaded()

const plugin::ImageFormats& imagePlugin(const std::string& path) {
  static std::once_flag once;
  static LoadedPlugin loaded;
  std::call_once(once, [] {
    plugin_needed = true;
    loaded = openPlugin();
  });
  if (!loaded.formats) throw InputError(path + ": cannot read or write this format: " + loaded.failure);
  return *loaded.formats;
}

}  // namespace

Image16 countsIfWhole(const Image& image) {
  for (float v : image.pixels) {
    if (!(v >= 0.0f && v <= 65535.0f) || v != std::floor(v)) return {};
  }
  Image16 counts{image.width, image.height, {}};
  counts.pixels.assign(image.pixels.begin(), image.pixels.end());
  return counts;
}

namespace {

// starcal's frame from decoded samples: integer files keep their counts as ADU, float files
// their values; colour becomes Rec. 709 luminance.
LoadedImage fromDecoded(const std::string& path, plugin::DecodedImage& decoded) {
  LoadedImage loaded;
  loaded.channels = decoded.channels;
  loaded.bits = decoded.bits;
  // Integer types come normalised to [0, 1]; undo that.
  const double scale = decoded.is_integer ? std::ldexp(1.0, loaded.bits) - 1.0 : 1.0;
  loaded.max_value = decoded.is_integer ? scale : 0.0;
  Image& image = loaded.image;
  image.width = decoded.width;
  image.height = decoded.height;
  const std::size_t pixel_count = static_cast<std::size_t>(decoded.width) * decoded.height;
  if (!decoded.grey_counts.empty()) {
    // Counts: exact, and the float frame follows from them without a second decode.
    image.pixels.assign(decoded.grey_counts.begin(), decoded.grey_counts.end());
    loaded.counts = Image16{decoded.width, decoded.height, std::move(decoded.grey_counts)};
    return loaded;
  }
  const int colour_channels = std::min(decoded.channels, 3);
  image.pixels.resize(pixel_count);
  for (std::size_t i = 0; i < pixel_count; ++i) {
    const float* px = &decoded.samples[i * colour_channels];
    double value = px[0];
    if (colour_channels == 3) value = 0.2126 * px[0] + 0.7152 * px[1] + 0.0722 * px[2];
    if (!std::isfinite(value)) throw InputError(path + ": image holds NaN or infinite pixel values");
    image.pixels[i] = static_cast<float>(value * scale);
  }
  if (!decoded.is_integer && decoded.channels == 1) loaded.counts = countsIfWhole(image);
  return loaded;
}

constexpr plugin::SizeLimits kSizeLimits{50000, kMaxImagePixels};

// The plugin names the temporary file it was writing; the user knows the file they asked for.
std::string namingTheFile(const std::string& message, const std::string& temporary, const std::string& path) {
  if (message.rfind(temporary, 0) == 0) return path + message.substr(temporary.size());
  return path + ": " + message;
}

std::string bytesAsString(const std::vector<unsigned char>& bytes, const std::string& path) {
  if (bytes.empty()) throw InputError(path + ": PNG encoding failed");
  return std::string(bytes.begin(), bytes.end());
}

// PNG, JPEG and TIFF are decoded in core, by their magic bytes, whatever the extension; the
// plugin gets every other file and the layouts that core's readers leave to it (CMYK, palette
// TIFF, ...). Returns "" or the reason, the file named.
// The file's first bytes, read once for every reader to recognise its format by.
std::size_t firstBytes(const std::string& path, unsigned char (&start)[8]) {
  std::FILE* file = std::fopen(path.c_str(), "rb");
  if (!file) return 0;
  const std::size_t size = std::fread(start, 1, sizeof start, file);
  std::fclose(file);
  return size;
}

std::string decode(const std::string& path, plugin::DecodedImage& decoded) {
  unsigned char start[8] = {};
  const std::size_t size = firstBytes(path, start);
  std::optional<std::string> failure;
  if (png::isPngStart(start, size)) {
    failure = png::read(path, kSizeLimits, decoded);
  } else if (jpeg::isJpegStart(start, size)) {
    failure = jpeg::read(path, kSizeLimits, decoded);
  } else if (tiff::isTiffStart(start, size)) {
    failure = tiff::read(path, kSizeLimits, decoded);
  }
  if (failure) return *failure;
  if (fits::looksLikeFits(path, start, size)) {
    if (const auto problem = fits::headerProblem(path)) return path + ": " + *problem;
  }
  decoded = {};
  return imagePlugin(path).read(path, kSizeLimits, decoded);
}

}  // namespace

bool imagePluginLoaded() { return plugin_needed; }

namespace {

// What no reader may open: opening a FIFO waits for a writer, a device may never end.
void refuseWhatIsNoImageFile(const std::string& path) {
  if (const auto why = whyUnreachable(path)) throw InputError(path + ": " + *why);
  std::error_code error;
  const auto status = std::filesystem::status(path, error);
  if (std::filesystem::is_directory(status)) throw InputError(path + ": is a directory, not an image");
  refuseIfNotRegularFile(path, status);
  if (std::filesystem::file_size(path, error) == 0) throw InputError(path + ": file is empty");
}

}  // namespace

LoadedImage loadImage(const std::string& path) {
  refuseWhatIsNoImageFile(path);
  plugin::DecodedImage decoded;
  if (const std::string failure = decode(path, decoded); !failure.empty()) throw InputError(failure);
  if (decoded.width <= 0 || decoded.height <= 0 || decoded.channels <= 0) throw InputError(path + ": image has no pixels");
  LoadedImage loaded = fromDecoded(path, decoded);
  loaded.date = imageDate(path);
  return loaded;
}

ImageSize imageSize(const std::string& path) {
  refuseWhatIsNoImageFile(path);
  unsigned char start[8] = {};
  const std::size_t size = firstBytes(path, start);
  std::optional<std::pair<int, int>> header;
  if (png::isPngStart(start, size)) {
    header = png::size(path);
  } else if (jpeg::isJpegStart(start, size)) {
    header = jpeg::size(path);
  } else if (tiff::isTiffStart(start, size)) {
    header = tiff::size(path);
  }
  if (header) return {header->first, header->second};
  const LoadedImage image = loadImage(path);  // other formats, and the reason a header is bad
  return {image.image.width, image.image.height};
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
  if (extension == ".png") {
    writeFileAtomically(path, bytesAsString(png::encodeGrey16(width, height, pixels.data()), path), Durability::kLater);
    return;
  }
  if (extension == ".tif" || extension == ".tiff") {
    writeAtomicallyWith(path, [&](const std::string& temporary) {
      const std::string failure = tiff::writeGrey16(temporary, width, height, pixels.data());
      if (!failure.empty()) throw InputError(namingTheFile(failure, temporary, path));
    });
    return;
  }
  const bool as_float = extension == ".fits" || extension == ".fit";
  const plugin::ImageFormats& formats = imagePlugin(path);
  writeAtomicallyWith(path, [&](const std::string& temporary) {
    const std::string failure = formats.write_grey16(temporary, width, height, pixels.data(), as_float);
    if (!failure.empty()) throw InputError(namingTheFile(failure, temporary, path));
  });
}

void writeImageRgb8(const std::string& path, int width, int height, const std::vector<std::uint8_t>& rgb) {
  if (lowerExtension(path) == ".png") {
    writeFileAtomically(path, bytesAsString(png::encodeRgb8(width, height, rgb.data()), path), Durability::kLater);
    return;
  }
  const plugin::ImageFormats& formats = imagePlugin(path);
  writeAtomicallyWith(path, [&](const std::string& temporary) {
    const std::string failure = formats.write_rgb8(temporary, width, height, rgb.data());
    if (!failure.empty()) throw InputError(namingTheFile(failure, temporary, path));
  });
}

std::vector<unsigned char> encodePngRgb8(int width, int height, const std::vector<std::uint8_t>& rgb) {
  std::vector<unsigned char> bytes = png::encodeRgb8(width, height, rgb.data());
  if (bytes.empty()) throw InputError("cannot encode PNG in memory");
  return bytes;
}

}  // namespace starcal
