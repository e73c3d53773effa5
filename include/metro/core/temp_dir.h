#pragma once
// Directories for the temporary files of out-of-core work (sort runs, triangle stores,
// bricks), and the low-level file I/O that every spilled structure shares.

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <string>

namespace metro {

class TempDir {
public:
  // A fresh, private directory "<parent>/<prefix>.XXXXXX", removed with its contents by the
  // destructor. `parent` empty means $TMPDIR, else /tmp. Throws IoError.
  TempDir(const std::string& parent, const std::string& prefix);
  // A named directory that outlives the process (the tmp dir of a run file, reused on
  // --resume): created if absent; removed by the destructor only after release(true).
  explicit TempDir(const std::string& path);
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;

  const std::string& path() const { return path_; }
  std::string file(const std::string& name) const { return path_ + "/" + name; }
  // A new file name in the directory, unique within this process: "<stem>.<n>" (from
  // any thread).
  std::string unique(const std::string& stem);
  // Whether the destructor removes the directory.
  void set_remove(bool remove) { remove_ = remove; }

private:
  std::string path_;
  bool remove_ = true;
  std::atomic<std::uint64_t> counter_{0};
};

// $TMPDIR, or /tmp.
std::string default_temp_parent();

// `path` made absolute from the working directory, lexically (no symbolic link followed;
// "-" stays "-").
std::string absolute_path(const std::string& path);

// Removes a file or a directory tree; errors are ignored.
void remove_tree(const std::string& path);

// The scratch meter: the bytes of the files under live TempDirs, as written through the
// wrappers below (their size after each write; a removed or truncated file gives its
// bytes back), and the largest total so far in this process: the JSON's
// timing.scratch_peak_bytes.
std::uint64_t scratch_bytes();
std::uint64_t scratch_peak_bytes();
// A file under a TempDir written by other means (a copy of standard input): its size now.
void scratch_note(const std::string& path);

// Thin wrappers over POSIX I/O that throw IoError (exit 3) naming the file.
int open_for_write(const std::string& path, bool truncate);
int open_for_read(const std::string& path);
// A file read once, front to back (a sort run): opened for reading and writing, so that
// give_back() can free what has been read.
int open_for_consuming(const std::string& path);
// Frees the file's blocks below `offset` (rounded down to 64 KiB) beyond the `freed` ones
// already freed (a hole; the size stays), and tells the scratch meter: the disk a merge
// reads from shrinks as the output it writes grows. Returns the new `freed`; a file
// system without holes frees nothing (no error).
std::uint64_t give_back(int fd, const std::string& path, std::uint64_t freed, std::uint64_t offset);
void write_all(int fd, const void* data, std::size_t n, const std::string& path);
void pwrite_all(int fd, const void* data, std::size_t n, std::uint64_t offset, const std::string& path);
void pread_all(int fd, void* data, std::size_t n, std::uint64_t offset, const std::string& path);
std::uint64_t file_size(const std::string& path);  // 0 if absent
bool file_exists(const std::string& path);
void rename_file(const std::string& from, const std::string& to);
void close_fd(int fd, const std::string& path);
// `data` as the file `path`, written as `path.part` and renamed when complete (a file that
// looks complete is); the .part is removed if the write fails.
void write_whole_file(const std::string& path, const std::string& data);

}  // namespace metro
