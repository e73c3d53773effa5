#pragma once
// The memory budget (--memory-limit): parsing, the default, and how much of it each
// part of a run gets (docs/memory.md).

#include <cstdint>
#include <string>

namespace metro {

// Installed RAM, and the cgroup (v2 or v1) limit of this process, 0 if none.
std::uint64_t physical_memory_bytes();
std::uint64_t cgroup_memory_limit_bytes();
// The default --memory-limit: half of the smaller of the two.
std::uint64_t default_memory_limit();
// The smallest budget metro accepts.
constexpr std::uint64_t kMinMemoryLimit = std::uint64_t(32) << 20;

// "512M", "4G", "1.5G", "64k", "123456" (bytes); K, M, G, T are powers of 1024 and an
// optional trailing "B"/"iB" is accepted. Throws UsageError.
std::uint64_t parse_size(const std::string& text, const std::string& option);
// 1536 MiB -> "1.5G"
std::string format_size(std::uint64_t bytes);

// How the budget (--memory-limit) is shared (docs/memory.md). The ingest runs alone; the
// sampling phase holds the index, up to four chunk buffers (triangles read ahead, samples
// computed, samples being written) and the stores that stayed in memory; --verify adds
// Embree over a piece of the other mesh at the end.
struct MemoryShares {
  static constexpr double ingest = 0.60;           // sorts and buffers of the ingest
  static constexpr double store_in_memory = 0.12;  // a triangle store this small stays in memory
  static constexpr double index = 0.45;            // the other mesh's grid, or its brick cache
  static constexpr double chunk = 0.05;            // one pivot chunk: triangles and sample buffers
  static constexpr double verify = 0.30;           // Embree over a piece of the other mesh
};
struct MemoryPlan {
  std::uint64_t total = 0;
  std::size_t ingest = 0, store_in_memory = 0, index = 0, chunk = 0, verify = 0;  // bytes, as MemoryShares
};
MemoryPlan plan_memory(std::uint64_t total);

// With a budget of 1 GiB or more, tells malloc to keep what is freed for what is allocated
// next (docs/memory.md, "Freed memory"): blocks up to 32 MiB from the heap, and the heap's
// top given back only past the budget / 64. A page that is given back and asked for again
// is first touched again, and on a virtual machine a first touch costs about 9 us a page (the
// dragon's `metro stats` touched 18,900 pages; now 15,700). Explicit malloc_trim calls
// still give everything back. Below 1 GiB, malloc's own rules: there the resident set
// matters more (the heap's blocks raised a 256M ingest's peak by 10 MB).
void keep_freed_memory(std::uint64_t budget);
// The pivot's vertex pass, before a side's chunks: with the other mesh's grid in memory,
// what the four chunks in flight take after it (4 x the chunk share); with bricks, whose
// cache fills as the vertices are located, one chunk's share.
inline std::size_t vertex_pass_memory(const MemoryPlan& plan, bool bricks) { return plan.chunk * (bricks ? 1 : 4); }

// What one triangle costs where the plan must guess it:
// - an in-memory grid at the peak of its build: the prepared triangles (152 bytes) and
//   their ids, and some 2.2 cell references each, held three times over while they are
//   sorted (about 110), then the final references and the tree;
constexpr std::uint64_t kGridBuildBytesPerTriangle = 300;
// - a brick's face: its prepared triangle, id and cell references in the brick's grid;
constexpr double kBrickBytesPerFace = 260.0;
// - Embree (--verify) with its BVH.
constexpr std::uint64_t kEmbreeBytesPerTriangle = 160;

// The process's peak resident set so far (getrusage), in bytes.
std::uint64_t peak_rss_bytes();

}  // namespace metro
