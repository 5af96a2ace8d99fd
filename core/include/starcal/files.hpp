#pragma once
// File helpers: every output is written so that nothing is ever half-written.
#include <filesystem>
#include <functional>
#include <optional>
#include <string>

namespace starcal {

// Writes `content` to a temporary file beside `path`, then renames it over `path`: a file that
// exists is whole. kSynced also waits for the disk before the rename; kLater leaves that to one
// syncFolder() after many files (a campaign's sidecars: one fsync each cost more than the work).
// A write the system refuses is an OutputError naming `path` and saying why (error.hpp).
enum class Durability { kSynced, kLater };
void writeFileAtomically(const std::string& path, const std::string& content, Durability durability = Durability::kSynced);
// Waits until everything written in the folder's file system has reached the disk (syncfs).
void syncFolder(const std::string& dir);
// Calls write(temporary_path) and renames the result to `path`; the temporary keeps the
// extension of `path` so that format-by-extension writers (OpenImageIO) still work. Whatever
// fails, the temporary is removed. A writer that cannot say why it failed (a library's stream)
// is taken to have met a full or read-only file system when its folder's is one: OutputError.
void writeAtomicallyWith(const std::string& path,
                         const std::function<void(const std::string& temporary_path)>& write);
// One file written from bytes, its failures OutputErrors naming `named_as` (the file a
// temporary stands for) with the system's errno: what writeFileAtomically writes with, for
// writers of more than one piece (a pattern database's header and payload).
class FileWriter {
 public:
  FileWriter(const std::string& file, std::string named_as);
  ~FileWriter();  // closes a file left unfinished by an error, without a word
  FileWriter(const FileWriter&) = delete;
  FileWriter& operator=(const FileWriter&) = delete;
  void write(const void* bytes, std::size_t size);
  // The file whole: on the disk too when kSynced, then closed.
  void finish(Durability durability);

 private:
  [[noreturn]] void fail(int error_number);
  int fd_ = -1;
  std::string named_as_;
};
// The whole file. A path that cannot be read is an InputError in the system's words (whyUnreachable).
std::string readTextFile(const std::string& path);
// An errno in the system's words, lower case, to end a line "<path>: ...": "too many levels of
// symbolic links", "permission denied" (strerror's text, taken thread-safely).
std::string errnoInWords(int error_number);
// Why `path` cannot even be looked at (stat follows it and fails): `when_missing` for ENOENT,
// the words a message about that path has always used; errnoInWords for any other errno (a
// symbolic-link loop, a folder on the way without permission, a name too long). nullopt when
// the path can be looked at.
std::optional<std::string> whyUnreachable(const std::string& path, const std::string& when_missing = "no such file");
// Refuses (InputError: "<path>: not a regular file (a FIFO)") a FIFO, socket or device, before
// anything opens it: opening a FIFO waits for a writer, a device may never end. Missing paths and
// folders are left to the caller's own message.
void refuseIfNotRegularFile(const std::string& path, std::filesystem::file_status status);
// The file a temporary of writeAtomicallyWith stands for ("." + stem + ".tmp-PID-N" + extension,
// as files.cpp names them): ".frame_0001.id.tmp-42-7.json" -> "frame_0001.id.json"; empty for
// any other name.
inline std::optional<std::string> targetOfTemporary(const std::string& name) {
  const std::size_t mark = name.find(".tmp-");
  if (name.size() < 2 || name[0] != '.' || mark == std::string::npos || mark < 2) return std::nullopt;
  std::size_t i = mark + 5;
  const auto digits = [&] {
    const std::size_t start = i;
    while (i < name.size() && name[i] >= '0' && name[i] <= '9') ++i;
    return i > start;
  };
  if (!digits() || i >= name.size() || name[i] != '-') return std::nullopt;
  ++i;
  if (!digits()) return std::nullopt;
  return name.substr(1, mark - 1) + name.substr(i);
}
// Creates an output folder and its parents; throws InputError naming it when that is impossible.
void createDirectories(const std::string& path);
// "dir/frame_0001.png" -> "dir/frame_0001"
std::string stripExtension(const std::string& path);
// "dir/Frame.FITS" -> ".fits": the extension, lower case, as the readers and folder listings compare it.
std::string lowerExtension(const std::string& path);
std::string joinPath(const std::string& directory, const std::string& name);
std::string fileName(const std::string& path);
std::string parentDirectory(const std::string& path);

// Sidecar naming, one convention for every command. A frame's name is its file name without the
// extension, or without the sidecar suffix for a sidecar ("frame_0001.spots.json" ->
// "frame_0001"); its sidecars are <dir>/<frame name><suffix>.
inline constexpr const char* kSidecarSuffixes[] = {".spots.json", ".id.json", ".truth.json", ".reference.json"};
std::string frameNameOf(const std::string& path);
std::string sidecarPath(const std::string& dir, const std::string& path, const std::string& suffix);
// Rendered frame i: "frame_0007".
std::string frameStem(int index);

}  // namespace starcal
