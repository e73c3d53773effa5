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
  write_whole_file(path, text);
}

}  // namespace metro::cli
