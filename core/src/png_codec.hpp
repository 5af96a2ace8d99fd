#pragma once
// PNG through libpng, in starcal itself: PNG is the format that starcal writes and that most
// star-sensor tools exchange, and reading it must not wait for the image plugin (image_plugin.hpp)
// and OpenImageIO's 250 libraries. Internal to core.
#include <cstdint>
#include <optional>
#include <utility>
#include <string>
#include <vector>

#include "image_plugin.hpp"

namespace starcal::png {

// True when a file's first bytes (`size` of them, up to 8) are the PNG signature, whatever its
// extension.
bool isPngStart(const unsigned char* start, std::size_t size);
// The width and height its header gives, without decoding (nullopt: no readable header).
std::optional<std::pair<int, int>> size(const std::string& path);

// Decodes like the plugin does (image_plugin.hpp): palette and grey below 8 bits expanded to 8
// bits, transparency to an alpha channel, samples left as they are (no gamma). Returns "" or
// the reason, the file named. Refuses sizes beyond `limits` before allocating.
std::string read(const std::string& path, const plugin::SizeLimits& limits, plugin::DecodedImage& out);

// PNG bytes of a single-channel 16-bit frame or an 8-bit RGB image. Frames are star fields: flat
// noise that deflate's match search and PNG's row filters cannot shorten, so they are written
// unfiltered with Huffman coding only. On a he2016 frame that took 12 ms for 627 kB, against
// 32 ms for 621 kB with zlib level 1 and adaptive filters (OpenImageIO's setting before).
std::vector<unsigned char> encodeGrey16(int width, int height, const std::uint16_t* pixels);
std::vector<unsigned char> encodeRgb8(int width, int height, const std::uint8_t* rgb);

}  // namespace starcal::png
