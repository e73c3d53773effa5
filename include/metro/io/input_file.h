#pragma once
// Buffered, sequential reading of an input file, for binary and text formats alike.
// The whole file is never read at once: a fixed buffer (1 MiB by default) slides over it,
// so memory is independent of the file size. Every failure becomes a ParseError naming
// the file and the byte (binary) or line (text) where it happened.

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "metro/core/error.h"
#include "metro/core/parse_number.h"

struct stat;

namespace metro {

// Opens an input mesh for reading: a regular file only. A directory, a FIFO (whose open()
// would wait for a writer for ever), a socket or a device is a ParseError at once (exit 2).
// Returns the descriptor; `st` gets its status.
int open_regular_file(const std::string& path, struct stat& st);

class InputFile {
public:
  // Opens `path` for reading. Throws ParseError ("cannot open: <reason>") when it cannot.
  explicit InputFile(std::string path, std::size_t buffer_bytes = std::size_t(1) << 20);
  ~InputFile();
  InputFile(const InputFile&) = delete;
  InputFile& operator=(const InputFile&) = delete;

  const std::string& path() const { return path_; }
  std::uint64_t size() const { return size_; }
  // Bytes consumed so far: the offset of the next byte to be read.
  std::uint64_t offset() const { return file_pos_ - (end_ - pos_); }
  std::uint64_t remaining() const { return size_ - offset(); }
  bool at_end();

  // ---- binary ----
  // A pointer to the next `n` bytes (n <= buffer size), consumed. Throws ParseError
  // "truncated: <what>" at the current byte if the file ends first.
  const char* take(std::size_t n, const char* what);
  // Like take() but returns nullptr, consuming nothing, if fewer than `n` bytes remain.
  const char* try_take(std::size_t n);
  // Copies the next `n` bytes into `dst` (any n), consumed.
  void read(void* dst, std::size_t n, const char* what);
  void skip(std::uint64_t n, const char* what);

  // ---- text ----
  // 1-based number of the line holding the next unread byte (newlines counted as read).
  std::uint64_t line() const { return line_; }
  // The next byte, or -1 at the end of the file; get() consumes it.
  int peek();
  int get();
  // Skips spaces, tabs, '\r' and, if `cross_lines`, newlines. Returns false at the end of
  // the file or, if !cross_lines, when a newline is reached (the newline is not consumed).
  bool skip_blanks(bool cross_lines);
  // The next whitespace-delimited token (after skip_blanks(cross_lines)); empty at the end
  // of the file or line. The view stays valid until the next call on this object.
  std::string_view token(bool cross_lines = true);
  // Reads up to and including the next '\n'; the line is returned without "\n" or "\r\n".
  // Returns false at the end of the file when nothing was read.
  bool read_line(std::string& out);
  // At the start of the file: consumes a UTF-8 byte order mark (EF BB BF) if there is one
  // (text formats; an editor's "UTF-8 with BOM"). Byte offsets still count it.
  void skip_utf8_bom();
  // Skips the rest of the current line including its newline.
  void skip_line();

  // Error helpers that fill in the path and the position.
  [[noreturn]] void fail_at_line(const std::string& what) const;
  [[noreturn]] void fail_at_byte(const std::string& what) const;
  [[noreturn]] void fail_at_byte(std::uint64_t byte, const std::string& what) const;

private:
  // Makes at least `n` bytes available (fewer only at the end of the file). Returns the
  // number available.
  std::size_t fill(std::size_t n);

  std::string path_;
  int fd_ = -1;
  std::uint64_t size_ = 0;
  std::uint64_t file_pos_ = 0;  // file offset of end_
  std::vector<char> buf_;
  char* pos_ = nullptr;
  char* end_ = nullptr;
  std::uint64_t line_ = 1;
  std::string scratch_;
};

}  // namespace metro
