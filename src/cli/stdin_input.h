#pragma once
// A mesh named "-": standard input, copied to a file of a private scratch directory first
// (the readers detect the format by content and read files; a pipe cannot be re-read), in
// a loop that stops on cancellation. Errors, warnings and reports that name that copy name
// "-" instead (Context::stdin_copy, main.cpp).

#include <atomic>
#include <memory>
#include <string>

#include "metro/core/temp_dir.h"

namespace metro::cli {

class StdinInput {
public:
  // If `path` is "-": copies standard input to the scratch directory (under `tmp_dir`, or
  // $TMPDIR) and makes `path` the copy's. Throws ParseError when standard input is a
  // terminal or cannot be read, Interrupted when `cancel` is set while copying.
  void take(std::string& path, const std::string& tmp_dir, const std::atomic<bool>* cancel);
  // The copy's path ("" if none).
  const std::string& copy() const { return copy_; }

private:
  std::unique_ptr<TempDir> dir_;
  std::string copy_;
};

// `text` with every occurrence of `copy` (if not empty) replaced by "-".
std::string name_stdin(std::string text, const std::string& copy);

}  // namespace metro::cli
