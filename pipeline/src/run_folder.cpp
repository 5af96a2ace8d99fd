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

// The PID the holder wrote into the lock file, "" when it cannot be read.
std::string holderOf(int fd) {
  char text[32] = {};
  const ssize_t got = ::pread(fd, text, sizeof text - 1, 0);
  std::string pid = got > 0 ? std::string(text, static_cast<std::size_t>(got)) : "";
  while (!pid.empty() && (pid.back() == '\n' || pid.back() == ' ')) pid.pop_back();
  return pid;
}

// The PID in <dir>/.starcal-lock, "" when there is none (the file removed, or never written).
std::string holderNamedIn(const std::string& dir) {
  const int fd = ::open(joinPath(dir, kLockName).c_str(), O_RDONLY | O_CLOEXEC | O_NOFOLLOW | O_NONBLOCK);
  if (fd < 0) return "";
  const std::string pid = holderOf(fd);
  ::close(fd);
  return pid;
}

// " (PID 4242)", or nothing when the holder's PID is unknown.
std::string pidInWords(const std::string& pid) { return pid.empty() ? "" : " (PID " + pid + ")"; }

InputError anotherWriter(const std::string& dir, const std::string& pid) {
  return InputError(dir + ": another starcal" + pidInWords(pid) +
                    " is writing into this folder; wait for it to finish or choose another --out");
}

// A writer locks the folder itself, not only .starcal-lock. A lock belongs to the file it was
// taken on: once .starcal-lock was deleted during a run (a clean-up script, a user tidying up),
// the next writer made a new file, locked that, and two runs wrote into one folder. A folder
// cannot be replaced under its writer that way (one holding files cannot be removed), and every
// path to it (a symlink, a bind mount, "..") reaches the same inode, so the same lock.
// .starcal-lock is locked as well: it holds the holder's PID for the refusal, older starcal
// versions lock it, and it is the only lock where a file system cannot lock a folder (NFS
// emulates flock with byte-range locks, which need a file open for writing).
//
// The folder's descriptor, locked; -1 where the file system cannot lock a folder. Throws when
// another writer holds the lock.
int lockFolderItself(const std::string& dir) {
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) throw InputError(dir + ": cannot open the folder to lock it (" + std::strerror(errno) + ")");
  if (::flock(fd, LOCK_EX | LOCK_NB) == 0) return fd;
  const int error = errno;
  ::close(fd);
  if (error == EWOULDBLOCK) throw anotherWriter(dir, holderNamedIn(dir));
  return -1;
}

int openLockFile(const std::string& dir) {
  const std::string path = joinPath(dir, kLockName);
  const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC | O_NOFOLLOW | O_NONBLOCK, 0644);
  if (fd < 0 && OutputError(path, errno).refusesEveryWrite()) throw OutputError(path, errno);
  if (fd < 0) throw InputError(path + ": cannot create the folder's lock file (" + std::strerror(errno) + ")");
  return fd;
}

// True when a writer holds `fd`'s lock (a shared lock is refused).
bool heldByAWriter(int fd) { return ::flock(fd, LOCK_SH | LOCK_NB) != 0 && errno == EWOULDBLOCK; }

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
  folder_fd_ = lockFolderItself(dir);
  try {
    lock_fd_ = openLockFile(dir);
  } catch (...) {
    if (folder_fd_ >= 0) ::close(folder_fd_);
    throw;
  }
  if (::flock(lock_fd_, LOCK_EX | LOCK_NB) != 0) {
    const std::string holder = holderOf(lock_fd_);
    ::close(lock_fd_);
    if (folder_fd_ >= 0) ::close(folder_fd_);
    throw anotherWriter(dir, holder);
  }
  const std::string pid = std::to_string(::getpid()) + "\n";
  if (::ftruncate(lock_fd_, 0) != 0 || ::pwrite(lock_fd_, pid.data(), pid.size(), 0) != static_cast<ssize_t>(pid.size())) {
    // The lock holds without the PID in it; only a refused second writer's message loses it.
  }
}

RunFolder::~RunFolder() {
  // Closing releases the locks.
  if (lock_fd_ >= 0) ::close(lock_fd_);
  if (folder_fd_ >= 0) ::close(folder_fd_);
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
  const int folder_fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  const int lock_fd = ::open(joinPath(dir, kLockName).c_str(), O_RDONLY | O_CLOEXEC | O_NOFOLLOW | O_NONBLOCK);
  const bool busy = (folder_fd >= 0 && heldByAWriter(folder_fd)) || (lock_fd >= 0 && heldByAWriter(lock_fd));
  const std::string holder = busy && lock_fd >= 0 ? holderOf(lock_fd) : "";
  if (folder_fd >= 0) ::close(folder_fd);
  if (lock_fd >= 0) ::close(lock_fd);
  if (busy) throw InputError(dir + ": a starcal run" + pidInWords(holder) + " is still writing into this folder; wait for it to finish");
}

namespace {

// True when `inner` is `outer` or lies inside it: `inner` or one of the folders above it is
// `outer`'s very folder (the same device and inode). Compared by identity, not by path, which a
// bind mount, a symlink or a path spelt with ".." changes while the folder stays the same.
bool isSameOrInside(const std::string& inner, const std::string& outer) {
  std::error_code error;
  const std::filesystem::path start = std::filesystem::weakly_canonical(std::filesystem::absolute(inner), error);
  for (std::filesystem::path folder = start;; folder = folder.parent_path()) {
    if (std::filesystem::equivalent(folder, outer, error)) return true;
    if (folder == folder.parent_path()) return false;
  }
}

}  // namespace

bool foldersOverlap(const std::string& a, const std::string& b) { return isSameOrInside(a, b) || isSameOrInside(b, a); }

std::string catalogRecordName(const std::string& resolved) {
  return resolved == kDeepCatalog ? resolved : std::filesystem::path(resolved).filename().string();
}

std::string catalogRecordChecksum(const std::string& resolved) {
  return resolved == kDeepCatalog ? "stellarium " + stellariumStarsDir() : fileChecksum(resolved);
}

}  // namespace starcal
