#include "starcal/run_folder.hpp"

#include "starcal/deep_catalog.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <sstream>

#include "starcal/error.hpp"
#include "starcal/files.hpp"

namespace starcal {
namespace {

constexpr const char* kLockName = ".starcal-lock";
constexpr const char* kManifestName = ".starcal-manifest";

// The PID the holder wrote into the lock file ("unknown" when it could not be read).
std::string holderOf(int fd) {
  char text[32] = {};
  const ssize_t got = ::pread(fd, text, sizeof text - 1, 0);
  std::string pid = got > 0 ? std::string(text, static_cast<std::size_t>(got)) : "";
  while (!pid.empty() && (pid.back() == '\n' || pid.back() == ' ')) pid.pop_back();
  return pid.empty() ? "unknown" : pid;
}

int openLockFile(const std::string& dir) {
  const std::string path = joinPath(dir, kLockName);
  const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC | O_NOFOLLOW | O_NONBLOCK, 0644);
  if (fd < 0) throw InputError(path + ": cannot create the folder's lock file (" + std::strerror(errno) + ")");
  return fd;
}

bool isBookkeeping(const std::string& name) { return name == kLockName || name == kManifestName; }

// A manifest half written by a writer that was killed; never live once the lock is ours.
bool isManifestTemporary(const std::string& name) { return targetOfTemporary(name) == std::string(kManifestName); }

void removeEach(const std::string& dir, const std::vector<std::string>& names) {
  for (const auto& name : names) {
    std::error_code ignored;
    std::filesystem::remove(std::filesystem::path(dir) / name, ignored);
  }
}

}  // namespace

RunFolder::RunFolder(const std::string& dir) : dir_(dir) {
  createDirectories(dir);
  lock_fd_ = openLockFile(dir);
  if (::flock(lock_fd_, LOCK_EX | LOCK_NB) != 0) {
    const std::string holder = holderOf(lock_fd_);
    ::close(lock_fd_);
    throw InputError(dir + ": another starcal (PID " + holder + ") is writing into this folder; wait for it to finish or choose another --out");
  }
  const std::string pid = std::to_string(::getpid()) + "\n";
  if (::ftruncate(lock_fd_, 0) != 0 || ::pwrite(lock_fd_, pid.data(), pid.size(), 0) != static_cast<ssize_t>(pid.size())) {
    // The lock holds without the PID in it; only a refused second writer's message loses it.
  }
}

RunFolder::~RunFolder() {
  if (lock_fd_ >= 0) ::close(lock_fd_);  // closing releases the lock
}

std::vector<std::string> RunFolder::contents() const {
  std::vector<std::string> names;
  for (const auto& entry : std::filesystem::directory_iterator(dir_)) {
    const std::string name = entry.path().filename().string();
    if (!isBookkeeping(name)) names.push_back(name);
  }
  std::sort(names.begin(), names.end());
  return names;
}

std::set<std::string> RunFolder::recorded() const {
  std::set<std::string> names;
  const std::string path = joinPath(dir_, kManifestName);
  std::error_code error;
  if (!std::filesystem::is_regular_file(path, error)) return names;
  std::istringstream lines(readTextFile(path));
  for (std::string line; std::getline(lines, line);) {
    if (!line.empty()) names.insert(line);
  }
  return names;
}

void RunFolder::record(const std::vector<std::string>& names) {
  std::set<std::string> all = recorded();
  const std::size_t before = all.size();
  all.insert(names.begin(), names.end());
  if (all.size() == before && std::filesystem::exists(joinPath(dir_, kManifestName))) return;
  std::string text;
  for (const auto& name : all) text += name + "\n";
  writeFileAtomically(joinPath(dir_, kManifestName), text);
}

void RunFolder::removeRecordedFiles() {
  const std::set<std::string> mine = recorded();
  const auto owned = [&](const std::string& name) {
    const auto target = targetOfTemporary(name);
    return mine.count(name) > 0 || (target && mine.count(*target) > 0) || isManifestTemporary(name);
  };
  const std::vector<std::string> names = contents();
  for (const auto& name : names) {
    const std::filesystem::path path = std::filesystem::path(dir_) / name;
    std::error_code error;
    if (!owned(name) || !std::filesystem::is_regular_file(std::filesystem::symlink_status(path, error))) {
      throw InputError(dir_ + ": --force removes only the files starcal recorded writing here, and " + name +
                       " is not one of them; nothing was removed (choose another --out, or move it away)");
    }
  }
  for (const auto& name : names) std::filesystem::remove(std::filesystem::path(dir_) / name);
  std::filesystem::remove(joinPath(dir_, kManifestName));
}

void RunFolder::removeStaleTemporaries() {
  const std::set<std::string> mine = recorded();
  std::vector<std::string> stale;
  for (const auto& name : contents()) {
    const auto target = targetOfTemporary(name);
    if ((target && mine.count(*target) > 0) || isManifestTemporary(name)) stale.push_back(name);
  }
  removeEach(dir_, stale);
}

bool RunFolder::clearUnfinishedClaim(const std::string& claim) {
  const bool claim_recorded = recorded().count(claim) > 0;
  const std::vector<std::string> names = contents();
  for (const auto& name : names) {
    const bool of_the_claim = isManifestTemporary(name) || (claim_recorded && targetOfTemporary(name) == claim);
    if (!of_the_claim) return false;
  }
  removeEach(dir_, names);
  return true;
}

std::string fileChecksum(const std::string& path) {
  const std::string bytes = readTextFile(path);
  std::uint64_t hash = 14695981039346656037ULL;
  for (unsigned char byte : bytes) hash = (hash ^ byte) * 1099511628211ULL;
  char text[17];
  std::snprintf(text, sizeof text, "%016llx", static_cast<unsigned long long>(hash));
  return text;
}

void requireNoWriterIn(const std::string& dir) {
  const std::string path = joinPath(dir, kLockName);
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NOFOLLOW | O_NONBLOCK);
  if (fd < 0) return;  // never locked by a writer of this version
  const bool busy = ::flock(fd, LOCK_SH | LOCK_NB) != 0;
  const std::string holder = busy ? holderOf(fd) : "";
  ::close(fd);
  if (busy) throw InputError(dir + ": a starcal run (PID " + holder + ") is still writing into this folder; wait for it to finish");
}

bool foldersOverlap(const std::string& a, const std::string& b) {
  std::error_code error;
  const std::filesystem::path pa = std::filesystem::weakly_canonical(std::filesystem::absolute(a), error);
  const std::filesystem::path pb = std::filesystem::weakly_canonical(std::filesystem::absolute(b), error);
  const auto within = [](const std::filesystem::path& inner, const std::filesystem::path& outer) {
    const std::filesystem::path relative = inner.lexically_relative(outer);
    return !relative.empty() && *relative.begin() != "..";
  };
  return within(pa, pb) || within(pb, pa);
}

std::string catalogRecordName(const std::string& resolved) {
  return resolved == kDeepCatalog ? resolved : std::filesystem::path(resolved).filename().string();
}

std::string catalogRecordChecksum(const std::string& resolved) {
  return resolved == kDeepCatalog ? "stellarium " + stellariumStarsDir() : fileChecksum(resolved);
}

}  // namespace starcal
