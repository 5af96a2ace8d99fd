#pragma once
// JPEG through libjpeg(-turbo), in starcal itself: most star cameras (Cedar, PiFinder, phone
// apps) deliver JPEG, and a one-shot `starcal detect x.jpg` must not wait for the image plugin
// (image_plugin.hpp) and OpenImageIO's 250 libraries. Internal to core.
#include <optional>
#include <utility>
#include <string>

#include "image_plugin.hpp"

namespace starcal::jpeg {

// True when a file's first bytes start with a JPEG start-of-image marker followed by another
// marker (FF D8 FF), whatever its extension.
bool isJpegStart(const unsigned char* start, std::size_t size);
// The width and height its header gives, without decoding (nullopt: no readable header).
std::optional<std::pair<int, int>> size(const std::string& path);

// Decodes 8-bit grey and colour (YCbCr or RGB) JPEG, baseline or progressive, to the plugin's
// DecodedImage, with the same libjpeg settings as OpenImageIO (its defaults), so the same bytes.
// Returns "" on success or the reason, the file named: a warning from libjpeg ("Premature end
// of JPEG file", "Corrupt JPEG data") refuses the file as truncated or corrupt. Refuses sizes
// beyond `limits` before decoding. Returns nothing for what it leaves to the plugin (CMYK, YCCK).
std::optional<std::string> read(const std::string& path, const plugin::SizeLimits& limits, plugin::DecodedImage& out);

}  // namespace starcal::jpeg
