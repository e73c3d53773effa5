#pragma once
// The temporary files' peak, estimated before any work from the inputs' headers (or
// sizes) and the memory plan, and checked against the free space of the scratch
// directory's file system: a run that cannot fit stops at once (exit 3) with the numbers,
// not after an hour (docs/memory.md, "Disk").

#include <cstdint>
#include <string>

#include "metro/core/memory_budget.h"

namespace metro {

// What the estimate knows of an input before reading it.
struct MeshEstimate {
  std::string path;
  std::uint64_t faces = 0;   // triangles: the header's face count, else from the file's size
  std::uint64_t vertices = 0;  // the header's vertex count, else 3 a face (a soup's)
  bool from_size = false;    // no count in the header: faces estimated from the bytes
  bool float_coords = true;  // the header declares float coordinates (else double is assumed)
};
MeshEstimate estimate_mesh(const std::string& path);

struct DiskPlan {
  std::uint64_t bytes = 0;  // the estimated peak of the temporary files
  std::string detail;       // the phase at the peak, for the error
};
// `metro A B` (and -s): the ingests, the stores left on disk, each side's brick files and
// vertex sort, and with --feature-edges each side's feature pass. The run file (-o) and a
// spill of the samples' errors are not counted.
DiskPlan plan_compare_disk(const MeshEstimate& a, const MeshEstimate& b, bool symmetric, const MemoryPlan& plan,
                           bool feature_edges = false);
// `metro stats FILE` with an ingest budget of `ingest_bytes` (of --memory-limit `total`).
DiskPlan plan_stats_disk(const MeshEstimate& m, std::uint64_t ingest_bytes, std::uint64_t total);

// The bytes free for an unprivileged writer on the file system of `dir` (the
// environment's METRO_TEST_FREE_BYTES instead, for tests).
std::uint64_t free_bytes(const std::string& dir);
// Throws IoError (exit 3) naming `dir` when it has less free space than the plan.
void check_disk(const std::string& dir, const DiskPlan& plan);

}  // namespace metro
