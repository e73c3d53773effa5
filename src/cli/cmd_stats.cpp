// metro stats FILE: Metro's "Mesh info" table, or the MESH JSON object.

#include <cstdio>

#include "cli.h"
#include "commands.h"
#include "metro/ingest/ingest.h"
#include "metro/io/mesh_reader.h"
#include "metro/core/memory_budget.h"
#include "metro/pipeline/disk_plan.h"
#include "progress_bar.h"
#include "stdin_input.h"

namespace metro::cli {

int run_stats(const std::vector<std::string>& args, Context& ctx) {
  StatsArgs a = parse_stats(args);
  ReadOptions ro;
  ro.grid_max_edge = a.grid_max_edge;
  set_read_options(ro);
  StdinInput in;
  in.take(a.file, a.tmp_dir, ctx.cancel);
  ctx.stdin_copy = in.copy();
  std::uint64_t budget = a.memory_limit ? a.memory_limit : default_memory_limit();
  keep_freed_memory(budget);
  ProgressBar bar(a.progress, a.progress_lines);
  Control control{&bar, ctx.cancel};
  TempDir scratch(a.tmp_dir, "metro-stats");
  IngestOptions o;
  o.memory_bytes = static_cast<std::size_t>(budget / 5 * 4);
  check_disk(scratch.path(), plan_stats_disk(estimate_mesh(a.file), o.memory_bytes, budget));
  o.crease_angle = a.crease_angle;
  IngestResult r = ingest_mesh(a.file, o, scratch, control);
  if (!in.copy().empty()) r.stats.file = "-";
  bar.end();
  if (!a.json.empty()) write_text_output(a.json, r.stats.to_json() + "\n");
  if (a.json != "-") std::fputs(stats_table(&r.stats, nullptr).c_str(), stdout);
  return 0;
}

}  // namespace metro::cli
