#pragma once
// The HTML report (the paper's window, its Figure 5, as one self-contained page): both
// meshes' statistics and each side's figures (the report's JSON, embedded and shown as
// tables), each side's histogram as inline SVG (linear or log, signed or not), a WebGL
// view of the forward pivot coloured by its error (three.js r111 from Debian's
// libjs-three, embedded at build time: no network) with the --color ramp and top, the
// signed ramp as a toggle, and the worst error regions beside it (a click flies there).
// A pivot of more than max_faces faces is shown simplified (html_mesh.h), and the page
// says so. From a run file: `compare --html` (its run file, temporary or -o's) and
// `query RUN.h5 report --html`. docs/formats.md, "HTML report".

#include <cstdint>
#include <optional>
#include <string>

#include "metro/core/control.h"

namespace metro {

class RunFile;

struct HtmlOptions {
  std::string out;
  std::optional<double> max_error;     // the colour scale's top (-e), else the side's max
  std::uint64_t max_faces = 1000000;   // --html-faces
  std::string mesh;                    // the forward pivot, if not where the run file says
  std::uint64_t memory = std::uint64_t(256) << 20;
  std::string tmp_dir;
};

// The regions listed: those above this fraction of the forward side's maximum, the
// largest kHtmlRegions of them.
constexpr double kHtmlRegionFraction = 0.5;
constexpr std::size_t kHtmlRegions = 20;

// Writes the page (through OUT.part, renamed when complete) with the figures of `report`
// (the report's JSON: compare's own, or result_of the run file's). MismatchError (exit 4)
// for a run whose forward side is not done.
void write_html_report(const RunFile& run, const std::string& report, const HtmlOptions& o,
                       const Control& ctl = Control());

}  // namespace metro
