#pragma once
// TriangleStore: a mesh's triangles with their coordinates inline, in the Morton order of
// their centroids, as the ingest leaves them (in memory, or in a file read block by block):
// what the sampler reads chunk by chunk and the index buckets into cells.

#include <algorithm>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "metro/core/vec.h"

namespace metro {

// A triangle of a store: its index in the file's face numbering and its corners.
struct StoredTriangle {
  std::uint32_t face;
  Triangle v;
};

class TriangleStore {
public:
  virtual ~TriangleStore() = default;
  // Triangles in the store (the mesh's face count).
  virtual std::uint64_t size() const = 0;
  // Triangles [first, first + n) in store order, converted to double. Thread-safe.
  virtual void read(std::uint64_t first, std::size_t n, std::vector<StoredTriangle>& out) const = 0;
  virtual bool in_memory() const = 0;
  // Bytes the store itself holds in memory.
  virtual std::uint64_t memory_bytes() const = 0;
  // Whether coordinates are stored as float32 (they are then exactly the input's).
  virtual bool float_coords() const = 0;
  // The file backing the store ("" in memory).
  virtual std::string path() const = 0;
  // Bytes per stored triangle.
  static std::size_t record_bytes(bool float_coords);
  // The frame of the store's order: the box in which the triangles are sorted by the
  // morton_key (ingest.h) of their centroids, (v[0] + v[1] + v[2]) / 3 in double, as the
  // ingest sets it; unknown for a store reopened without it.
  const std::optional<Box3>& order_frame() const { return frame_; }
  void set_order_frame(const Box3& frame) { frame_ = frame; }

private:
  std::optional<Box3> frame_;
};

// Reopens a store file written by an earlier ingest (store_path), e.g. on --resume.
std::unique_ptr<TriangleStore> open_store(const std::string& path, bool float_coords,
                                          const std::optional<Box3>& frame = std::nullopt);

// The store read in order, kStoreBlock triangles at a time into `buffer`:
// visit(first, buffer) for each block, `first` its first triangle's place in the store.
constexpr std::size_t kStoreBlock = std::size_t(1) << 16;
template <class Visit>
void for_each_block(const TriangleStore& store, std::vector<StoredTriangle>& buffer, Visit&& visit) {
  const std::uint64_t n = store.size();
  for (std::uint64_t first = 0; first < n; first += kStoreBlock) {
    store.read(first, static_cast<std::size_t>(std::min<std::uint64_t>(kStoreBlock, n - first)), buffer);
    visit(first, buffer);
  }
}

}  // namespace metro
