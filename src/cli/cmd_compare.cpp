// metro A B: the comparison.

#include "cli.h"
#include "commands.h"
#include "metro/error.h"

namespace metro::cli {

int run_compare(const std::vector<std::string>& args, Context&) {
  CompareOptions o = parse_compare(args);
  (void)o;
  throw UsageError("the comparison is not available yet");
}

int run_query(const std::vector<std::string>& args, Context&) {
  QueryArgs q = parse_query(args);
  (void)q;
  throw UsageError("queries are not available yet");
}

}  // namespace metro::cli
