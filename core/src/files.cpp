#include "starcal/files.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cerrno>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>
#include <utility>

#include "starcal/error.hpp"

namespace starcal {
namespace {

std::string temporaryPathFor(const std::string& path) {
  // Unique per process and call, so parallel writers never share a temporary.
  static std::atomic<unsigned long> counter{0};
  const std::filesystem::path target(path);
  const std::string stem = target.stem().string();
  const std::string extension = target.extension().string();
  const std::string unique = ".tmp-" + std::to_string(::getpid()) + "-" + std::to_string(counter++);
  return (target.parent_path() / ("." + stem + unique + extension)).string();
}

void removeQuietly(const std::string& path) {
  std::error_code ignored;
  std::filesystem::remove(path, ignored);
}

// How the file system holding `file` refuses every write, if it does: read-only (EROFS), or no
// block or inode left to this user (ENOSPC). Asked of a writer that failed without saying why,
// while its temporary still exists: the temporary may hold the last free blocks.
std::optional<int> refusalOfFileSystemOf(const std::string& file) {
  struct statvfs status {};
  if (::statvfs(parentDirectory(file).c_str(), &status) != 0) return std::nullopt;
  if ((status.f_flag & ST_RDONLY) != 0) return EROFS;
  if (status.f_bavail == 0 || (status.f_files > 0 && status.f_favail == 0)) return ENOSPC;
  return std::nullopt;
}

void renameInto(const std::string& temporary, const std::string& path) {
  if (::rename(temporary.c_str(), path.c_str()) != 0) throw OutputError(path, errno);
}

}  // namespace

void writeAtomicallyWith(const std::string& path,
                         const std::function<void(const std::string&)>& write) {
  const std::string temporary = temporaryPathFor(path);
  try {
    write(temporary);
    renameInto(temporary, path);
  } catch (const OutputError&) {
    removeQuietly(temporary);
    throw;
  } catch (...) {
    const std::optional<int> refusal = refusalOfFileSystemOf(temporary);
    removeQuietly(temporary);
    if (refusal) throw OutputError(path, *refusal);
    throw;
  }
}

FileWriter::FileWriter(const std::string& file, std::string named_as) : named_as_(std::move(named_as)) {
  fd_ = ::open(file.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0666);
  if (fd_ < 0) fail(errno);
}

FileWriter::~FileWriter() {
  if (fd_ >= 0) ::close(fd_);
}

void FileWriter::write(const void* bytes, std::size_t size) {
  const char* next = static_cast<const char*>(bytes);
  while (size > 0) {
    const ssize_t written = ::write(fd_, next, size);
    if (written < 0 && errno == EINTR) continue;
    if (written <= 0) fail(written < 0 ? errno : EIO);
    next += written;
    size -= static_cast<std::size_t>(written);
  }
}

void FileWriter::finish(Durability durability) {
  if (durability == Durability::kSynced && ::fsync(fd_) != 0) fail(errno);
  // Some file systems (NFS) report a full disk only when the file is closed. Linux closes the
  // file even when close() says EINTR, so that is no failure.
  if (::close(std::exchange(fd_, -1)) != 0 && errno != EINTR) fail(errno);
}

void FileWriter::fail(int error_number) { throw OutputError(named_as_, error_number); }

void writeFileAtomically(const std::string& path, const std::string& content, Durability durability) {
  writeAtomicallyWith(path, [&](const std::string& temporary) {
    FileWriter file(temporary, path);
    file.write(content.data(), content.size());
    file.finish(durability);
  });
}

void refuseIfNotRegularFile(const std::string& path, std::filesystem::file_status status) {
  if (!std::filesystem::exists(status) || std::filesystem::is_regular_file(status) || std::filesystem::is_directory(status)) return;
  std::string kind = "not a file";
  switch (status.type()) {
    case std::filesystem::file_type::fifo: kind = "a FIFO"; break;
    case std::filesystem::file_type::socket: kind = "a socket"; break;
    case std::filesystem::file_type::character: kind = "a character device"; break;
    case std::filesystem::file_type::block: kind = "a block device"; break;
    default: break;
  }
  throw InputError(path + ": not a regular file (" + kind + ")");
}

std::string errnoInWords(int error_number) {
  std::string text = std::error_code(error_number, std::generic_category()).message();
  if (!text.empty() && text[0] >= 'A' && text[0] <= 'Z') text[0] = static_cast<char>(text[0] - 'A' + 'a');
  return text;
}

std::optional<std::string> whyUnreachable(const std::string& path, const std::string& when_missing) {
  struct stat status {};
  if (::stat(path.c_str(), &status) == 0) return std::nullopt;
  const int error_number = errno;
  return error_number == ENOENT ? when_missing : errnoInWords(error_number);
}

std::string readTextFile(const std::string& path) {
  if (const auto why = whyUnreachable(path)) throw InputError(path + ": " + *why);
  std::error_code error;
  const auto status = std::filesystem::status(path, error);
  if (std::filesystem::is_directory(status)) throw InputError(path + ": is a directory, not a file");
  refuseIfNotRegularFile(path, status);
  errno = 0;
  std::ifstream file(path, std::ios::binary);
  // The stat above succeeded: the opening itself was refused (no read permission, say).
  if (!file) throw InputError(path + ": cannot open file" + (errno != 0 ? " (" + errnoInWords(errno) + ")" : ""));
  std::ostringstream content;
  content << file.rdbuf();
  if (file.bad()) throw InputError(path + ": read error");
  return content.str();
}

std::string stripExtension(const std::string& path) {
  const std::filesystem::path p(path);
  return (p.parent_path() / p.stem()).string();
}

std::string lowerExtension(const std::string& path) {
  std::string extension = std::filesystem::path(path).extension().string();
  std::transform(extension.begin(), extension.end(), extension.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return extension;
}

std::string joinPath(const std::string& directory, const std::string& name) {
  return (std::filesystem::path(directory) / name).string();
}

std::string fileName(const std::string& path) {
  return std::filesystem::path(path).filename().string();
}

std::string parentDirectory(const std::string& path) {
  const auto parent = std::filesystem::path(path).parent_path();
  return parent.empty() ? "." : parent.string();
}

void syncFolder(const std::string& dir) {
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY);
  if (fd < 0) throw InputError(dir + ": cannot open folder to sync it");
  const bool synced = ::syncfs(fd) == 0;
  ::close(fd);
  if (!synced) throw InputError(dir + ": sync to disk failed");
}

void createDirectories(const std::string& path) {
  std::error_code error;
  std::filesystem::create_directories(path, error);
  std::error_code ignored;
  if (std::filesystem::is_directory(path, ignored)) return;
  if (error && OutputError(path, error.value()).refusesEveryWrite()) throw OutputError(path, error.value());
  throw InputError(path + ": cannot create output folder");
}

std::string frameNameOf(const std::string& path) {
  const std::string name = fileName(path);
  for (const std::string suffix : kSidecarSuffixes) {
    if (name.size() > suffix.size() && name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0) {
      return name.substr(0, name.size() - suffix.size());
    }
  }
  return std::filesystem::path(name).stem().string();
}

std::string sidecarPath(const std::string& dir, const std::string& path, const std::string& suffix) {
  return joinPath(dir, frameNameOf(path) + suffix);
}

std::string frameStem(int index) {
  char name[32];
  std::snprintf(name, sizeof name, "frame_%04d", index);
  return name;
}

}  // namespace starcal
