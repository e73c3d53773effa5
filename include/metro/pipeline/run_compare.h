#pragma once
// run_compare: `metro A B` — the whole comparison, as the paper's section 3 describes it:
// ingest both meshes, then per side (A sampled against B; with -s also B against A) build
// the spatial index of the other mesh, scan-convert the pivot chunk by chunk (Morton order,
// bounded memory), find each sample's nearest point, and accumulate the signed errors.
// Every sample and per-face aggregate can go to a run file (run_file.h), and the visual
// outputs come from it (colorize.h).

#include "metro/compare/compare.h"
#include "metro/compare/compare_options.h"
#include "metro/run/run_file.h"

namespace metro {

// Runs the comparison. Throws ParseError / InputError (inputs), IoError (outputs, temporary
// files), MismatchError (--resume on another run), Interrupted (Control's cancel flag;
// with a run file, what was committed stays resumable).
CompareResult run_compare(const CompareOptions& options, const Control& control = Control());

// What a resumed run must share with the one that made its run file.
RunIdentity identity_of(const CompareOptions& o);

// An output path that could not be written once the work is done: a directory, or in a
// directory that is missing or not writable. IoError (exit 3), to be thrown before any
// work. "" and "-" (stdout) pass.
void check_output(const std::string& path, const char* what);

// The comparison's result as far as a run file goes (no timing).
CompareResult result_of(const RunSummary& run);

}  // namespace metro
