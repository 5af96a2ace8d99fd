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
// Creates an output folder and its parents; throws InputError naming it when that is impossible.
void createDirectories(const std::string& path);
// "dir/frame_0001.png" -> "dir/frame_0001"
std::string stripExtension(const std::string& path);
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
