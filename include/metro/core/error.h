#pragma once
// The exception family of the library. The library never prints and never exits;
// the command-line front catches these once and maps them to SPEC.md's exit codes:
//   UsageError 1, ParseError / InputError 2, IoError 3, MismatchError 4, InternalError 5,
//   Interrupted 130.

#include <cstdint>
#include <stdexcept>
#include <string>

namespace metro {

// Base of every metro error. what() is the complete one-line message, without the
// "metro: error: " prefix, e.g. "bunny.ply: line 12: vertex index 40000 out of range".
class Error : public std::runtime_error {
public:
  explicit Error(const std::string& message) : std::runtime_error(message) {}
};

// A bad option or option value (exit 1).
class UsageError : public Error {
public:
  explicit UsageError(const std::string& message) : Error(message) {}
};

// An input mesh that cannot be read (exit 2): a missing file, a format that is not
// recognised, a malformed or truncated body, an out-of-range index. Carries the path
// and, where known, the 1-based line (text formats) or the 0-based byte offset
// (binary formats) of the problem.
class ParseError : public Error {
public:
  enum class Where { none, line, byte };
  ParseError(std::string path, Where where, std::uint64_t position, const std::string& what);
  const std::string& path() const { return path_; }
  Where where() const { return where_; }
  std::uint64_t position() const { return position_; }
  const std::string& detail() const { return detail_; }

private:
  std::string path_;
  Where where_;
  std::uint64_t position_;
  std::string detail_;
};

ParseError parse_error_at_line(const std::string& path, std::uint64_t line, const std::string& what);
ParseError parse_error_at_byte(const std::string& path, std::uint64_t byte, const std::string& what);
ParseError parse_error(const std::string& path, const std::string& what);

// Valid syntax whose content metro cannot work with (exit 2): a pivot with no faces,
// more vertices than 32-bit indices can address.
class InputError : public Error {
public:
  explicit InputError(const std::string& message) : Error(message) {}
};

// An output that cannot be written (exit 3): disk full, permission, a file-size limit.
class IoError : public Error {
public:
  explicit IoError(const std::string& message) : Error(message) {}
};

// --resume on a run file made by another command, other inputs or other options (exit 4);
// also a query on a run file that is not complete (without --partial).
class MismatchError : public Error {
public:
  explicit MismatchError(const std::string& message) : Error(message) {}
};

// A broken internal invariant (exit 5, "internal error: ..."): a bug of metro's, never a
// fault of the inputs or the outputs. The one class for every such check, so that none
// of them passes as an I/O error (exit 3).
class InternalError : public Error {
public:
  explicit InternalError(const std::string& message) : Error(message) {}
};

// SIGINT or SIGTERM arrived; the work done so far has been committed (exit 130).
class Interrupted : public Error {
public:
  Interrupted() : Error("interrupted") {}
};

// The message of errno for an I/O failure on `path`, e.g. "out.h5: No space left on device".
std::string errno_message(const std::string& path, int err);

}  // namespace metro
