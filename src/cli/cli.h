#pragma once
// The command-line front: parsing of `metro A B`, `metro stats` and `metro query` into the
// library's option structs. Every value is typed and range-checked; a bad option or value
// throws UsageError (exit 1). --help and --version throw Exit with the text to print.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "metro/compare/compare_options.h"

namespace metro::cli {

// Thrown for --help / --version: print `text` on stdout and exit 0.
struct Exit {
  std::string text;
};

CompareOptions parse_compare(const std::vector<std::string>& args);

struct StatsArgs {
  std::string file;
  std::string json;  // "" none, "-" stdout
  double crease_angle = 30;
  double grid_max_edge = 4;  // ReadOptions (range images)
  std::uint64_t memory_limit = 0;
  std::string tmp_dir;
  bool progress = true;
  bool progress_lines = false;  // --progress lines
};
StatsArgs parse_stats(const std::vector<std::string>& args);

struct QueryArgs {
  std::string run_file;
  std::string what;  // summary, histogram, colorize, region, above, report
  std::string side = "forward";
  std::string json;
  bool partial = false;
  std::uint8_t include = 0;  // --include beyond,boundary: SampleFlag bits taken back
  // histogram
  unsigned bins = 256;
  std::optional<double> max_error;
  bool signed_histogram = false;
  bool possible = false;  // above --possible
  bool regions = false;   // above --regions
  std::vector<std::string> percentiles;  // summary --percentiles P,...
  std::string png, csv;
  // colorize / above
  std::string out;
  std::string mode = "vertex";
  std::string mesh;
  // report
  std::string html;
  std::uint64_t html_faces = 1000000;
  // region
  double box[6] = {0, 0, 0, 0, 0, 0};
  // above
  double threshold = 0;
  std::uint64_t memory_limit = 0;
  std::string tmp_dir;
  bool progress = true;
  bool progress_lines = false;  // --progress lines
};
QueryArgs parse_query(const std::vector<std::string>& args);

std::string compare_help();
std::string stats_help();
std::string query_help();
std::string version_text();

}  // namespace metro::cli
