// Output files that a second writer, a reader or a mistaken path cannot destroy (docs/hdf5-schema.md, "Safe
// output"): a lock per output, a policy for existing files, and whole-file writes by rename.
#pragma once

#include <stdexcept>
#include <string>
#include <vector>

namespace sph {

// An exclusive lock on an output: the file `target + ".lock"` beside it, held with flock() for the lifetime
// of the object (the kernel releases it when the process dies, so a killed run leaves no stale lock). The
// lock file holds a line naming the holder (pid, host, command, start time) for the message of the next one.
class OutputLock {
 public:
  // Throws OutputError naming the holder when another process holds the lock, or when the lock file cannot
  // be created (the directory is missing or not writable). `what` names the output in messages
  // ("output.file", "the sweep directory").
  OutputLock(const std::string& target, const std::string& what);
  ~OutputLock();  // removes the lock file, then releases the lock
  OutputLock(const OutputLock&) = delete;
  OutputLock& operator=(const OutputLock&) = delete;
  const std::string& lock_path() const { return path_; }

 private:
  std::string path_;
  int fd_ = -1;
};

// An output that cannot be written safely; the CLI exits with status 5 (output error).
struct OutputError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// True when a and b name the same existing file (same device and inode: hard links and other spellings too).
bool same_file(const std::string& a, const std::string& b);

// True when another open file description holds a flock() on `path` (HDF5 takes one on every file it has
// open, shared for readers and exclusive for writers, unless HDF5_USE_FILE_LOCKING=FALSE).
bool held_open_elsewhere(const std::string& path);

// The "schema" attribute of an HDF5 file at `path`, or "" when it is not an HDF5 file or has none.
std::string hdf5_schema_of(const std::string& path);

// The policy for an output about to be written:
// - absent: fine (its directory must exist);
// - the same file as one of `inputs`: always refused;
// - existing, without `overwrite`: refused, with what the file is and the options (--overwrite, --resume);
// - existing, with `overwrite`: refused unless it is an HDF5 file whose schema is `schema` (the same kind of
//   file this command writes; an empty `schema` accepts a text file of the command's own, see
//   `text_header`), and refused while another process holds it open.
// `key` names the output in messages ("output.file", "--out"). Throws OutputError.
void check_output(const std::string& path, const std::string& key, bool overwrite, const std::string& schema,
                  const std::vector<std::string>& inputs, const std::string& text_header = "");

// Writes `text` to `path` atomically: a new file beside it (path + ".tmp-PID"), flushed to disk, then renamed
// over `path`. Readers see the old file or the new one, never a part. Throws OutputError.
void write_text_atomically(const std::string& path, const std::string& text);

// Renames `from` over `to` after flushing `from` to disk (fsync of the file and of the directory). Throws
// OutputError.
void rename_durably(const std::string& from, const std::string& to);

}  // namespace sph
