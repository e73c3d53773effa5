#include "metro/core/error.h"

#include <cstring>

namespace metro {

namespace {
std::string compose(const std::string& path, ParseError::Where where, std::uint64_t position,
                    const std::string& what) {
  std::string m = path + ": ";
  if (where == ParseError::Where::line) m += "line " + std::to_string(position) + ": ";
  if (where == ParseError::Where::byte) m += "byte " + std::to_string(position) + ": ";
  return m + what;
}
}  // namespace

ParseError::ParseError(std::string path, Where where, std::uint64_t position,
                       const std::string& what)
    : Error(compose(path, where, position, what)),
      path_(std::move(path)),
      where_(where),
      position_(position),
      detail_(what) {}

ParseError parse_error_at_line(const std::string& path, std::uint64_t line,
                               const std::string& what) {
  return ParseError(path, ParseError::Where::line, line, what);
}

ParseError parse_error_at_byte(const std::string& path, std::uint64_t byte,
                               const std::string& what) {
  return ParseError(path, ParseError::Where::byte, byte, what);
}

ParseError parse_error(const std::string& path, const std::string& what) {
  return ParseError(path, ParseError::Where::none, 0, what);
}

std::string errno_message(const std::string& path, int err) {
  return path + ": " + std::strerror(err);
}

}  // namespace metro
