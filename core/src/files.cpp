#include "starcal/files.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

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

}  // namespace

void writeAtomicallyWith(const std::string& path,
                         const std::function<void(const std::string&)>& write) {
  const std::string temporary = temporaryPathFor(path);
  try {
    write(temporary);
    std::filesystem::rename(temporary, path);
  } catch (...) {
    std::error_code ignored;
    std::filesystem::remove(temporary, ignored);
    throw;
  }
}

void writeFileAtomically(const std::string& path, const std::string& content, Durability durability) {
  writeAtomicallyWith(path, [&](const std::string& temporary) {
    std::FILE* file = std::fopen(temporary.c_str(), "wb");
    if (!file) throw InputError(path + ": cannot create file");
    const bool written = std::fwrite(content.data(), 1, content.size(), file) == content.size();
    const bool flushed = std::fflush(file) == 0 && (durability == Durability::kLater || ::fsync(::fileno(file)) == 0);
    const bool closed = std::fclose(file) == 0;
    if (!written || !flushed || !closed) throw InputError(path + ": write failed (disk full?)");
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

std::string readTextFile(const std::string& path) {
  std::error_code error;
  const auto status = std::filesystem::status(path, error);
  if (std::filesystem::is_directory(status)) throw InputError(path + ": is a directory, not a file");
  refuseIfNotRegularFile(path, status);
  std::ifstream file(path, std::ios::binary);
  if (!file) throw InputError(path + ": cannot open file");
  std::ostringstream content;
  content << file.rdbuf();
  if (file.bad()) throw InputError(path + ": read error");
  return content.str();
}

std::string stripExtension(const std::string& path) {
  const std::filesystem::path p(path);
  return (p.parent_path() / p.stem()).string();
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
  if (!std::filesystem::is_directory(path, error)) throw InputError(path + ": cannot create output folder");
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
