#pragma once
// File helpers: every output is written so that nothing is ever half-written.
#include <functional>
#include <string>

namespace starcal {

// Writes `content` to a temporary file beside `path`, flushes it, then renames it over `path`.
void writeFileAtomically(const std::string& path, const std::string& content);
// Calls write(temporary_path) and renames the result to `path`; the temporary keeps the
// extension of `path` so that format-by-extension writers (OpenImageIO) still work.
void writeAtomicallyWith(const std::string& path,
                         const std::function<void(const std::string& temporary_path)>& write);
std::string readTextFile(const std::string& path);
// "dir/frame_0001.png" -> "dir/frame_0001"
std::string stripExtension(const std::string& path);
std::string joinPath(const std::string& directory, const std::string& name);
std::string fileName(const std::string& path);
std::string parentDirectory(const std::string& path);

}  // namespace starcal
