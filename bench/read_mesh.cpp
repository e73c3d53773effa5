// read_mesh: MB/s of one pass of metro's streaming reader over a file (docs/performance.md),
// to set against `cat FILE > /dev/null` from the page cache.
//
//   read_mesh FILE [--reps N]     (best of N passes, default 3; run once before to warm the cache)
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "metro/core/error.h"
#include "metro/io/mesh_reader.h"

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: read_mesh FILE [--reps N]\n");
    return 1;
  }
  const std::string path = argv[1];
  int reps = 3;
  if (argc == 4 && std::string(argv[2]) == "--reps") reps = std::atoi(argv[3]);
  try {
    double best = 1e300;
    std::uint64_t bytes = 0, v = 0, f = 0;
    std::string format;
    for (int r = 0; r < reps; ++r) {
      const auto t0 = std::chrono::steady_clock::now();
      auto reader = metro::open_mesh(path);
      metro::MeshChunk chunk;
      double sink = 0;  // touch what was read so that nothing is optimised away
      while (reader->next(chunk, 1 << 16)) {
        if (!chunk.vertices.empty()) sink += chunk.vertices.back().x;
        if (!chunk.faces.empty()) sink += chunk.faces.back()[0];
      }
      const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      if (sink == 0.123456789) std::puts("");
      best = std::min(best, dt);
      bytes = reader->bytes_total();
      v = reader->vertices_read();
      f = reader->faces_read();
      format = metro::format_name(reader->format());
    }
    std::printf("%s\t%s\t%llu\t%llu\t%llu\t%.3f\t%.0f\n", path.c_str(), format.c_str(),
                static_cast<unsigned long long>(bytes), static_cast<unsigned long long>(v),
                static_cast<unsigned long long>(f), best, bytes / best / 1e6);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "read_mesh: %s\n", e.what());
    return 2;
  }
}
