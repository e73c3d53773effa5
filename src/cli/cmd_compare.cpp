// metro A B: the comparison.

#include <cstdio>

#include "cli.h"
#include "commands.h"
#include "metro/pipeline/run_compare.h"
#include "metro/core/error.h"
#include "progress_bar.h"

namespace metro::cli {

int run_compare(const std::vector<std::string>& args, Context& ctx) {
  CompareOptions o = parse_compare(args);
  ProgressBar bar(o.progress);
  Control control{&bar, ctx.cancel};
  if (!o.output.empty()) ctx.interrupted_note = "; the committed work is in " + o.output + " (continue with --resume)";
  CompareResult r = run_compare(o, control);
  bar.end();
  for (const auto& w : r.warnings) std::fprintf(stderr, "metro: warning: %s\n", w.c_str());
  if (!o.json.empty()) write_text_output(o.json, report_json(r));
  if (o.json != "-") std::fputs(report_text(r, o.verbosity).c_str(), stdout);
  return 0;
}

}  // namespace metro::cli
