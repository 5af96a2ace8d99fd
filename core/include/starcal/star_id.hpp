#pragma once
// Star ids name their catalogue: "HR 2491" (the bundled Bright Star Catalogue), "HIP 32349"
// (Hipparcos, in the deep catalog), "STL 3-120456" (a deep-catalog star that Stellarium's data
// carry without a catalogue number: its file level and record there; see docs/formats.md).
#include <compare>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

namespace starcal {

enum class Catalogue : std::uint8_t { kHR, kHIP, kStellarium };

struct StarId {
  Catalogue catalogue = Catalogue::kHR;
  std::int64_t number = 0;
  friend auto operator<=>(const StarId&, const StarId&) = default;
};

inline StarId hrStar(std::int64_t hr) { return {Catalogue::kHR, hr}; }

// For unordered containers: an HR star hashes as its number did when ids were HR numbers, so
// sums over such containers run in the same order as before (and give the same bits).
struct StarIdHash {
  std::size_t operator()(const StarId& id) const {
    return static_cast<std::size_t>(id.number) ^ (static_cast<std::size_t>(id.catalogue) << 56);
  }
};

// "HR", "HIP", "STL": the code files write beside the number.
std::string catalogueCode(Catalogue catalogue);
std::optional<Catalogue> catalogueFromCode(std::string_view code);
// "HR 2491", "HIP 32349", "STL 3-120456".
std::string toString(const StarId& id);
// The record number of a Stellarium star without a catalogue number: level * 10^8 + record.
inline constexpr std::int64_t kStellariumLevelStride = 100000000;

}  // namespace starcal
