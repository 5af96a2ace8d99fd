#pragma once
// TIFF through libtiff, in starcal itself: scientific cameras and starcal's own `render --format
// tif` write TIFF, and reading or writing it must not wait for the image plugin
// (image_plugin.hpp) and OpenImageIO's 250 libraries. Internal to core.
#include <cstdint>
#include <optional>
#include <utility>
#include <string>

#include "image_plugin.hpp"

namespace starcal::tiff {

// True when a file's first bytes are a classic TIFF header ("II*\0" or "MM\0*"), whatever its
// extension.
bool isTiffStart(const unsigned char* start, std::size_t size);
// The first image's width and height, without decoding (nullopt: no readable header).
std::optional<std::pair<int, int>> size(const std::string& path);

// Decodes the first image of the file when it holds 8- or 16-bit unsigned or 32-bit float grey
// or RGB samples (with or without alpha), in strips or tiles, under any compression but JPEG,
// to the plugin's DecodedImage: the same values as OpenImageIO reads, alpha left as stored.
// Returns "" on success or the reason, the file named: a strip or tile that cannot be read
// refuses the file as truncated or corrupt. Refuses sizes beyond `limits` before decoding.
// Returns nothing for what it leaves to the plugin (palette, CMYK, YCbCr, JPEG inside TIFF,
// other sample types, planes stored apart).
std::optional<std::string> read(const std::string& path, const plugin::SizeLimits& limits, plugin::DecodedImage& out);

// Writes a single-channel 16-bit frame, uncompressed (deflate took 10x longer than the write
// and shrinks star-field noise little). Returns "" or the reason, `path` named.
std::string writeGrey16(const std::string& path, int width, int height, const std::uint16_t* pixels);

}  // namespace starcal::tiff
