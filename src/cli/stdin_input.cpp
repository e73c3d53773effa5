#include "stdin_input.h"

#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <vector>

#include "metro/core/error.h"

namespace metro::cli {

void StdinInput::take(std::string& path, const std::string& tmp_dir, const std::atomic<bool>* cancel) {
  if (path != "-") return;
  if (!copy_.empty()) throw UsageError("only one of the meshes can be read from standard input (-)");
  if (::isatty(STDIN_FILENO)) throw ParseError("-", ParseError::Where::none, 0, "standard input is a terminal, not a mesh");
  dir_ = std::make_unique<TempDir>(tmp_dir, "metro-stdin");
  const std::string copy = dir_->file("stdin");
  std::FILE* out = std::fopen(copy.c_str(), "wb");
  if (!out) throw IoError(copy + ": cannot create the copy of standard input: " + std::strerror(errno));
  std::vector<char> buf(std::size_t(1) << 20);
  for (;;) {
    if (cancel && cancel->load()) {
      std::fclose(out);
      throw Interrupted();
    }
    const ssize_t got = ::read(STDIN_FILENO, buf.data(), buf.size());
    if (got < 0 && errno == EINTR) continue;
    if (got < 0) {
      std::fclose(out);
      throw ParseError("-", ParseError::Where::none, 0, std::string("cannot read standard input: ") + std::strerror(errno));
    }
    if (got == 0) break;
    if (std::fwrite(buf.data(), 1, static_cast<std::size_t>(got), out) != static_cast<std::size_t>(got)) {
      std::fclose(out);
      throw IoError(copy + ": cannot write the copy of standard input (disk full?)");
    }
  }
  if (std::fclose(out) != 0) throw IoError(copy + ": cannot write the copy of standard input (disk full?)");
  scratch_note(copy);  // (scratch space: the meter counts it)
  copy_ = copy;
  path = copy;
}

std::string name_stdin(std::string text, const std::string& copy) {
  if (copy.empty()) return text;
  for (std::size_t at = text.find(copy); at != std::string::npos; at = text.find(copy, at + 1)) text.replace(at, copy.size(), "-");
  return text;
}

}  // namespace metro::cli
