// libFuzzer harness of the mesh readers (scripts/fuzz.sh): the input's bytes are written
// to a file named with METRO_FUZZ_EXT (".ply", ".off", ... or "" for the format detector
// alone) and ingested as metro ingests a mesh: read, validated, welded, measured, stored.
// A metro::Error is the expected answer to a bad file; anything else (a crash, a sanitizer
// report, another exception, a leak, a hang past libFuzzer's -timeout, memory past its
// -rss_limit_mb) is a finding.

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>

#include "metro/core/error.h"
#include "metro/core/temp_dir.h"
#include "metro/ingest/ingest.h"
#include "metro/io/mesh_reader.h"

#ifndef METRO_FUZZ_EXT
#define METRO_FUZZ_EXT ".ply"
#endif

namespace {

metro::TempDir& scratch() {
  static metro::TempDir dir("", "metro-fuzz");
  return dir;
}

void write(const std::string& path, const std::uint8_t* data, std::size_t size) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) std::abort();
  if (size && std::fwrite(data, 1, size, f) != size) std::abort();
  std::fclose(f);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = scratch().file(std::string("input") + METRO_FUZZ_EXT);
  write(path, data, size);
  try {
    if (std::string(METRO_FUZZ_EXT).empty()) {
      (void)metro::detect_format(path);
      return 0;
    }
    metro::IngestOptions o;
    o.memory_bytes = std::size_t(32) << 20;
    o.build_store = true;
    o.store_memory_max = std::size_t(8) << 20;
    metro::TempDir work(scratch().path(), "ingest");
    (void)metro::ingest_mesh(path, o, work);
  } catch (const metro::Error&) {
  }
  return 0;
}
