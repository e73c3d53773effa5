#include <cstdio>

#include "commands.h"
#include "metro/core/error.h"
#include "metro/core/temp_dir.h"

namespace metro::cli {

void write_text_output(const std::string& path, const std::string& text) {
  if (path == "-") {
    if (std::fwrite(text.data(), 1, text.size(), stdout) != text.size() || std::fflush(stdout) != 0)
      throw IoError("stdout: write failed");
    return;
  }
  std::string part = path + ".part";
  int fd = open_for_write(part, true);
  try {
    write_all(fd, text.data(), text.size(), part);
  } catch (...) {
    close_fd(fd, part);
    remove_tree(part);
    throw;
  }
  close_fd(fd, part);
  rename_file(part, path);
}

}  // namespace metro::cli
