#pragma once
// The cache folder starcal keeps its derived files in (pattern databases, the converted deep
// catalog): what is there, emptying it, and a size limit kept by evicting the oldest files.
#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace starcal {

// Files starcal writes to the cache: patterns-*.bin, deep-catalog-*.bin, bsc-motions-*.bin.
// Nothing else in the folder is listed, counted or removed.
bool isStarcalCacheFile(const std::string& file_name);

struct CacheEntry {
  std::string path;
  std::uint64_t bytes = 0;
  double age_days = 0.0;  // since it was last written
};
// starcal's files in the folder, newest first (none when the folder does not exist).
std::vector<CacheEntry> cacheEntries(const std::string& cache_dir);

// Removes starcal's files from the folder; returns how many. A file that cannot be removed (a
// read-only folder) is an InputError naming it, once the others are removed.
int clearCache(const std::string& cache_dir);

// `starcal cache list`: one line per file (size, age, path, and its label from `labels` by file
// name, where it has one), then the total and the limit. InputError when there is no cache
// folder (`cache_dir` empty).
std::string cacheListing(const std::string& cache_dir, const std::map<std::string, std::string>& labels = {});
// InputError when there is no cache folder to list or clear.
void requireCacheFolder(const std::string& cache_dir);

// The limit: $STARCAL_CACHE_LIMIT_MB (0 to 1e9 MB), else 512 MB. UsageError naming the variable
// for anything else (a word, a negative number, inf, 1e30).
std::uint64_t cacheLimitBytes();

// A cache file this process uses (wrote, or mapped): never evicted while it runs.
void keepWhileRunning(const std::string& path);
// Removes the oldest of starcal's files until they take at most `limit_bytes`, never `keep` (the
// file just written, which a caller is about to use) nor a file kept by keepWhileRunning.
void evictOldestBeyond(const std::string& cache_dir, std::uint64_t limit_bytes, const std::string& keep);

// Says on stderr, once per cache folder in this process, that `what` ("the pattern database")
// cannot be written there and why (`problem`: "no space left on device"): "cache DIR: cannot
// write the pattern database (no space left on device); it is rebuilt each run".
void warnCacheNotWritten(const std::string& cache_dir, const std::string& what, const std::string& problem);

}  // namespace starcal
