// metro A B: the comparison.

#include <cstdio>

#include "cli.h"
#include "commands.h"
#include "metro/pipeline/run_compare.h"
#include "metro/core/cluster.h"
#include "metro/core/error.h"
#include "progress_bar.h"
#include "stdin_input.h"

namespace metro::cli {

int run_compare(const std::vector<std::string>& args, Context& ctx) {
  CompareOptions o = parse_compare(args);
  if ((o.mesh_a == "-" || o.mesh_b == "-") && o.resume)
    throw UsageError("--resume cannot continue a run whose mesh came from standard input (-): save it to a file");
  // Under mpirun every rank reads both files itself; standard input is rank 0's alone.
  if (Cluster::many() && (o.mesh_a == "-" || o.mesh_b == "-"))
    throw UsageError("under mpirun a mesh cannot come from standard input (-): give its file");
  const bool lead = Cluster::rank() == 0;  // the one that reports (docs/distributed.md)
  StdinInput in;
  in.take(o.mesh_a, o.tmp_dir, ctx.cancel);
  in.take(o.mesh_b, o.tmp_dir, ctx.cancel);
  ctx.stdin_copy = in.copy();
  ProgressBar bar(o.progress && lead, o.progress_lines);
  Control control{&bar, ctx.cancel};
  if (!o.output.empty()) ctx.interrupted_note = "; the committed work is in " + o.output + " (continue with --resume)";
  CompareResult r = run_compare(o, control);
  bar.end();
  if (!lead) return 0;
  for (const auto& w : r.warnings) std::fprintf(stderr, "metro: warning: %s\n", name_stdin(w, in.copy()).c_str());
  if (!o.json.empty()) write_text_output(o.json, name_stdin(report_json(r), in.copy()));
  if (o.json != "-") std::fputs(name_stdin(report_text(r, o.verbosity), in.copy()).c_str(), stdout);
  return 0;
}

}  // namespace metro::cli
