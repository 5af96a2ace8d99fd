#pragma once
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <string>

// A broken invariant stops the fuzzer with a crash report and the input that caused it.
#define ASSERT_OR_TRAP(condition) \
  do {                            \
    if (!(condition)) __builtin_trap(); \
  } while (false)

// The readers take file paths (as the CLI does), so each input goes through a scratch file.
inline std::string scratchFile(const std::uint8_t* data, std::size_t size, const char* extension) {
  const std::string path = "/tmp/starcal_fuzz_" + std::to_string(::getpid()) + extension;
  std::FILE* file = std::fopen(path.c_str(), "wb");
  if (file) {
    std::fwrite(data, 1, size, file);
    std::fclose(file);
  }
  return path;
}
