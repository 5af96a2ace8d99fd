#pragma once
// A 64-bit checksum of cache files (pattern databases, the converted deep catalog) and of what
// they were made from. It guards against a damaged or truncated file, not against tampering.
#include <cstddef>
#include <cstdint>
#include <cstring>

namespace starcal {

// Over payloads of tens of megabytes, 8 bytes a step in four independent lanes (a byte-wise
// FNV-1a over the same bytes took a third of a one-frame `identify`).
class PayloadChecksum {
 public:
  void add(const void* data, std::size_t size) {
    const auto* bytes = static_cast<const unsigned char*>(data);
    std::size_t i = 0;
    for (; i + 32 <= size; i += 32) {
      for (int lane = 0; lane < 4; ++lane) mix(lane, wordAt(bytes + i + 8 * lane));
    }
    for (; i + 8 <= size; i += 8) mix(0, wordAt(bytes + i));
    std::uint64_t tail = size;  // the length too, so that trailing zero bytes count
    for (; i < size; ++i) tail = (tail << 8) | bytes[i];
    mix(1, tail);
  }
  std::uint64_t value() const {
    std::uint64_t h = 0;
    for (std::uint64_t lane : lanes_) h = (h ^ lane) * kPrime + 0x9e3779b97f4a7c15ULL;
    return h ^ (h >> 29);
  }

 private:
  static constexpr std::uint64_t kPrime = 1099511628211ULL;
  static std::uint64_t wordAt(const unsigned char* p) {
    std::uint64_t word;
    std::memcpy(&word, p, sizeof word);
    return word;
  }
  void mix(int lane, std::uint64_t word) {
    std::uint64_t h = (lanes_[lane] ^ word) * kPrime;
    lanes_[lane] = h ^ (h >> 32);
  }
  std::uint64_t lanes_[4] = {14695981039346656037ULL, 1, 2, 3};
};

}  // namespace starcal
