#pragma once
// The subcommands of the metro executable. Each returns the exit code; errors are thrown
// as metro exceptions and mapped to exit codes by main().

#include <atomic>
#include <string>
#include <vector>

namespace metro::cli {

struct Context {
  const std::atomic<bool>* cancel = nullptr;
  // What main() adds to "interrupted" (e.g. how to resume), set by the command.
  std::string interrupted_note;
  // The copy of standard input of a mesh named "-" (stdin_input.h): messages name it "-".
  std::string stdin_copy;
};

int run_compare(const std::vector<std::string>& args, Context& ctx);
int run_stats(const std::vector<std::string>& args, Context& ctx);
int run_query(const std::vector<std::string>& args, Context& ctx);

// Writes `text` to `path` ("-" = stdout), replacing the file atomically. Throws IoError.
void write_text_output(const std::string& path, const std::string& text);

}  // namespace metro::cli
