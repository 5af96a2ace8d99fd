#include "fits_header.hpp"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <vector>

#include "starcal/files.hpp"

namespace starcal::fits {
namespace {

constexpr std::size_t kCard = 80, kBlock = 2880;
constexpr std::size_t kMostHeaderBlocks = 64;  // 2 304 cards: no camera writes more

// The integer value of a card "KEYWORD = value", or nothing when it holds none.
std::optional<long long> integerValue(const std::string& card) {
  if (card.size() < 10 || card[8] != '=') return std::nullopt;
  const std::string value = card.substr(10, 20);
  char* end = nullptr;
  const long long number = std::strtoll(value.c_str(), &end, 10);
  if (end == value.c_str()) return std::nullopt;
  return number;
}

std::string keywordOf(const std::string& card) {
  std::string keyword = card.substr(0, 8);
  keyword.erase(keyword.find_last_not_of(' ') + 1);
  return keyword;
}

}  // namespace

bool looksLikeFits(const std::string& path, const unsigned char* start, std::size_t size) {
  const std::string extension = lowerExtension(path);
  if (extension == ".fits" || extension == ".fit" || extension == ".fts") return true;
  return size >= 6 && std::memcmp(start, "SIMPLE", 6) == 0;
}

std::optional<std::string> headerProblem(const std::string& path) {
  std::error_code error;
  const std::uintmax_t file_size = std::filesystem::file_size(path, error);
  if (error) return "cannot read the file's size";
  std::ifstream in(path, std::ios::binary);
  std::vector<char> header(std::min<std::uintmax_t>(file_size, kMostHeaderBlocks * kBlock));
  in.read(header.data(), static_cast<std::streamsize>(header.size()));
  if (file_size < kBlock || !in) return "not a FITS file: shorter than one 2880-byte header block";
  if (std::string(header.data(), 9) != "SIMPLE  =") return "not a FITS file: it does not begin with the card 'SIMPLE  ='";
  long long bitpix = 0, axes = -1, pixels = 1;
  for (std::size_t at = 0; at + kCard <= header.size(); at += kCard) {
    const std::string card(header.data() + at, kCard);
    const std::size_t index = at / kCard + 1;
    if (std::any_of(card.begin(), card.end(), [](char c) { return c < 0x20 || c > 0x7e; })) {
      return "damaged FITS header: card " + std::to_string(index) + " holds bytes that are not printable ASCII";
    }
    const std::string keyword = keywordOf(card);
    if (keyword == "END") {
      if (bitpix == 0 || axes < 0) return "damaged FITS header: BITPIX or NAXIS is missing before END";
      const std::uintmax_t header_bytes = (at / kBlock + 1) * kBlock;
      const long double data_bytes = axes == 0 ? 0.0L : static_cast<long double>(pixels) * (std::llabs(bitpix) / 8);
      if (data_bytes > static_cast<long double>(file_size - std::min(file_size, header_bytes))) {
        return "truncated FITS file: its header gives " + std::to_string(static_cast<unsigned long long>(data_bytes)) +
               " bytes of pixels, the file holds " + std::to_string(file_size - std::min(file_size, header_bytes)) + " after the header";
      }
      return std::nullopt;
    }
    if (keyword == "BITPIX") {
      const auto value = integerValue(card);
      if (!value || (*value != 8 && *value != 16 && *value != 32 && *value != 64 && *value != -32 && *value != -64)) {
        return "damaged FITS header: BITPIX must be 8, 16, 32, 64, -32 or -64";
      }
      bitpix = *value;
    } else if (keyword == "NAXIS") {
      const auto value = integerValue(card);
      if (!value || *value < 0 || *value > 999) return "damaged FITS header: NAXIS must be 0 to 999";
      axes = *value;
    } else if (keyword.size() > 5 && keyword.compare(0, 5, "NAXIS") == 0) {
      const auto value = integerValue(card);
      if (!value || *value < 0 || *value > 1'000'000'000) return "damaged FITS header: " + keyword + " must be a count of pixels";
      pixels = *value == 0 ? 0 : pixels * std::min<long long>(*value, 1'000'000'000);
      pixels = std::min<long long>(pixels, 1'000'000'000'000LL);
    }
  }
  return "damaged FITS header: no END card in its first " + std::to_string(std::min(header.size(), kMostHeaderBlocks * kBlock) / kBlock) +
         " blocks";
}

}  // namespace starcal::fits
