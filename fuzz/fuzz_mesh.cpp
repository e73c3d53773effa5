// libFuzzer harness of the mesh readers (scripts/fuzz.sh): the input's bytes are written
// to a file named with METRO_FUZZ_EXT (".ply", ".off", ... or "" for the format detector
// alone) and ingested as metro ingests a mesh: read, validated, welded, measured, stored.
// A metro::Error is the expected answer to a bad file; anything else (a crash, a sanitizer
// report, another exception, a leak, a hang past libFuzzer's -timeout, memory past its
// -rss_limit_mb) is a finding.

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

#include "fuzz_input.h"
#include "metro/core/error.h"
#include "metro/core/temp_dir.h"
#include "metro/ingest/ingest.h"
#include "metro/io/mesh_reader.h"

#ifndef METRO_FUZZ_EXT
#define METRO_FUZZ_EXT ".ply"
#endif

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = metro::fuzz::write_input(std::string("input") + METRO_FUZZ_EXT, data, size);
  try {
    if (std::string(METRO_FUZZ_EXT).empty()) {
      (void)metro::detect_format(path);
      return 0;
    }
    metro::IngestOptions o;
    o.memory_bytes = std::size_t(32) << 20;
    o.build_store = true;
    o.store_memory_max = std::size_t(8) << 20;
    metro::TempDir work(metro::fuzz::scratch().path(), "ingest");
    (void)metro::ingest_mesh(path, o, work);
  } catch (const metro::Error&) {
  }
  return 0;
}
