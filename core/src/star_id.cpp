#include "starcal/star_id.hpp"

namespace starcal {
namespace {

constexpr std::pair<Catalogue, const char*> kCodes[] = {
    {Catalogue::kHR, "HR"}, {Catalogue::kHIP, "HIP"}, {Catalogue::kStellarium, "STL"}};

}  // namespace

std::string catalogueCode(Catalogue catalogue) {
  for (const auto& [kind, code] : kCodes) {
    if (kind == catalogue) return code;
  }
  return "HR";
}

std::optional<Catalogue> catalogueFromCode(std::string_view code) {
  for (const auto& [kind, name] : kCodes) {
    if (code == name) return kind;
  }
  return std::nullopt;
}

std::string toString(const StarId& id) {
  if (id.catalogue == Catalogue::kStellarium) {
    return "STL " + std::to_string(id.number / kStellariumLevelStride) + "-" +
           std::to_string(id.number % kStellariumLevelStride);
  }
  return catalogueCode(id.catalogue) + " " + std::to_string(id.number);
}

}  // namespace starcal
