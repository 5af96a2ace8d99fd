#pragma once
// A run's output folder, owned by one writer at a time. The writer holds an exclusive lock on
// the folder itself and on <dir>/.starcal-lock for as long as it writes (a second writer is
// refused, naming the holder's PID; deleting the lock file does not let it in), and keeps a manifest, <dir>/.starcal-manifest, of every file it writes there, recorded
// before the file is written. --force and the clean-up of a killed run remove only files the
// manifest names (and the manifest's own temporaries): never a user's file, whatever its name.
#include <set>
#include <string>
#include <vector>

namespace starcal {

class RunFolder {
 public:
  // Creates `dir` if needed and locks it; InputError when another process holds the lock.
  explicit RunFolder(const std::string& dir);
  ~RunFolder();
  RunFolder(const RunFolder&) = delete;
  RunFolder& operator=(const RunFolder&) = delete;

  const std::string& dir() const { return dir_; }
  // Everything in the folder but the lock and the manifest (file names, sorted).
  std::vector<std::string> contents() const;
  // The file names the manifest holds.
  std::set<std::string> recorded() const;
  // Adds `names` to the manifest (written atomically), before they are written.
  void record(const std::vector<std::string>& names);
  // Removes the files the manifest names and temporaries of them, then empties the manifest.
  // Throws InputError naming the first entry that starcal did not record, before removing any.
  void removeRecordedFiles();
  // Removes the temporaries of recorded files that a killed writer left (none is live: the
  // lock is held).
  void removeStaleTemporaries();
  // True when the folder is unclaimed: empty, or holding only what a writer killed while it
  // claimed the folder left (temporaries of the manifest, and of `claim` when the manifest
  // records it), which are then removed. Their writer is dead: the lock is ours.
  bool clearUnfinishedClaim(const std::string& claim);

 private:
  std::string dir_;
  int folder_fd_ = -1;  // the folder's own descriptor, locked (-1 where folders cannot be locked)
  int lock_fd_ = -1;    // .starcal-lock, locked, the holder's PID in it
};

// A checksum of a file's bytes (64-bit FNV-1a, 16 hex digits): tells another version of an input
// from the one a run recorded, not tampering.
std::string fileChecksum(const std::string& path);
// How run.json records a catalog (a resolvedCatalogChoice): the CSV's file name and checksum, or
// "deep" and the folder its stars are read from.
std::string catalogRecordName(const std::string& resolved);
std::string catalogRecordChecksum(const std::string& resolved);

// A reader of a run folder (calibrate of its .id.json files) is refused while a writer holds it:
// it would read a run half done, or two runs mixed.
void requireNoWriterIn(const std::string& dir);

// The relation that must not hold between a run's --out and its --from-images folder: the same
// folder, or one inside the other. Compared by device and inode, folder by folder up to the
// root: a bind mount, a symlink or ".." names the same folder by another path.
bool foldersOverlap(const std::string& a, const std::string& b);

}  // namespace starcal
