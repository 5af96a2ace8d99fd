#include "starcal/cache_folder.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <mutex>
#include <set>

#include "starcal/error.hpp"

namespace starcal {
namespace {

// The largest limit taken, a petabyte: more is a typing mistake, and beyond 2^64 bytes the
// conversion would wrap (1e30 became 0, which emptied the cache).
constexpr double kLargestCacheLimitMb = 1e9;
constexpr std::uint64_t kDefaultCacheLimitBytes = 512ull * 1000 * 1000;

// The cache files this process wrote or mapped (their paths, normalised).
std::mutex kept_mutex;
std::set<std::string>& keptFiles() {
  static std::set<std::string> kept;
  return kept;
}
std::string normalised(const std::string& path) { return std::filesystem::path(path).lexically_normal().string(); }

// The cache folders this process has warned of. Process-wide, like the kept files: a field search
// makes dozens of database sets, and each would warn of the same folder again.
std::mutex warned_mutex;
std::set<std::string>& warnedFolders() {
  static std::set<std::string> warned;
  return warned;
}

}  // namespace

bool isStarcalCacheFile(const std::string& name) {
  const bool ours = name.rfind("patterns-", 0) == 0 || name.rfind("deep-catalog-", 0) == 0 || name.rfind("bsc-motions-", 0) == 0;
  return ours && name.size() > 4 && name.compare(name.size() - 4, 4, ".bin") == 0;
}

std::vector<CacheEntry> cacheEntries(const std::string& cache_dir) {
  std::vector<CacheEntry> entries;
  std::error_code error;
  const auto now = std::filesystem::file_time_type::clock::now();
  for (const auto& entry : std::filesystem::directory_iterator(cache_dir, error)) {
    if (!entry.is_regular_file(error) || !isStarcalCacheFile(entry.path().filename().string())) continue;
    const auto written = entry.last_write_time(error);
    const double age_s = std::chrono::duration<double>(now - written).count();
    entries.push_back({entry.path().string(), entry.file_size(error), age_s / 86400.0});
  }
  std::sort(entries.begin(), entries.end(), [](const CacheEntry& a, const CacheEntry& b) {
    return a.age_days != b.age_days ? a.age_days < b.age_days : a.path < b.path;
  });
  return entries;
}

void requireCacheFolder(const std::string& cache_dir) {
  if (cache_dir.empty()) throw InputError("no cache folder: set STARCAL_CACHE_DIR or HOME, or give --cache-dir");
}

std::string cacheListing(const std::string& cache_dir, const std::map<std::string, std::string>& labels) {
  requireCacheFolder(cache_dir);
  std::string listing;
  std::uint64_t total = 0;
  char line[64];
  for (const auto& entry : cacheEntries(cache_dir)) {
    std::snprintf(line, sizeof line, "%8.1f MB  %6.1f days old  ", entry.bytes / 1e6, entry.age_days);
    const auto label = labels.find(std::filesystem::path(entry.path).filename().string());
    listing += line + entry.path + (label == labels.end() ? "" : "  (" + label->second + ")") + "\n";
    total += entry.bytes;
  }
  std::snprintf(line, sizeof line, "%.1f MB in ", total / 1e6);
  listing += line + cache_dir;
  std::snprintf(line, sizeof line, " (limit %.0f MB: ", cacheLimitBytes() / 1e6);
  return listing + line + "the oldest files go beyond it; STARCAL_CACHE_LIMIT_MB sets it)\n";
}

int clearCache(const std::string& cache_dir) {
  int removed = 0;
  std::string kept;  // the first file that could not be removed, and why
  for (const auto& entry : cacheEntries(cache_dir)) {
    std::error_code error;
    if (std::filesystem::remove(entry.path, error)) {
      ++removed;
    } else if (error && kept.empty()) {
      kept = entry.path + ": cannot remove this cache file (" + error.message() + ")";
    }
  }
  if (!kept.empty()) {
    throw InputError(kept + "; " + std::to_string(removed) +
                     " other file(s) were removed: make the folder writable, or remove the file yourself");
  }
  return removed;
}

std::uint64_t cacheLimitBytes() {
  const char* text = std::getenv("STARCAL_CACHE_LIMIT_MB");
  if (!text || !*text) return kDefaultCacheLimitBytes;
  char* end = nullptr;
  const double mb = std::strtod(text, &end);
  if (end == text || *end != '\0' || !(mb >= 0.0 && mb <= kLargestCacheLimitMb)) {  // also inf and nan
    throw UsageError(std::string("STARCAL_CACHE_LIMIT_MB: '") + text +
                     "' is not a number of megabytes from 0 to 1e9; give one, or unset it for the default, 512");
  }
  return static_cast<std::uint64_t>(mb * 1e6);
}

void keepWhileRunning(const std::string& path) {
  const std::lock_guard<std::mutex> lock(kept_mutex);
  keptFiles().insert(normalised(path));
}

void evictOldestBeyond(const std::string& cache_dir, std::uint64_t limit_bytes, const std::string& keep) {
  std::vector<CacheEntry> entries = cacheEntries(cache_dir);  // newest first
  std::uint64_t total = 0;
  for (const auto& entry : entries) total += entry.bytes;
  keepWhileRunning(keep);
  const std::lock_guard<std::mutex> lock(kept_mutex);
  for (auto it = entries.rbegin(); it != entries.rend() && total > limit_bytes; ++it) {
    if (keptFiles().count(normalised(it->path)) > 0) continue;
    std::error_code error;
    // Another process may be reading it: its mapping stays valid after the unlink (POSIX).
    if (std::filesystem::remove(it->path, error)) total -= it->bytes;
  }
}

void warnCacheNotWritten(const std::string& cache_dir, const std::string& what, const std::string& problem) {
  {
    const std::lock_guard<std::mutex> lock(warned_mutex);
    if (!warnedFolders().insert(normalised(cache_dir)).second) return;
  }
  std::fprintf(stderr, "starcal: warning: cache %s: cannot write %s (%s); it is rebuilt each run\n", cache_dir.c_str(), what.c_str(),
               problem.c_str());
}

}  // namespace starcal
