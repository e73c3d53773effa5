// Blosc for the packed runs (packed_file.h): the one file that includes it.
#include "metro/ingest/packed_file.h"

#include <blosc.h>

namespace metro::packing {

std::size_t max_frame(std::size_t raw_bytes) {
  return kHeader + raw_bytes + BLOSC_MAX_OVERHEAD;
}

void pack(const void* raw, std::size_t n, std::size_t record_bytes, std::vector<char>& out) {
  const std::size_t raw_bytes = n * record_bytes, at = out.size();
  out.resize(at + max_frame(raw_bytes));
  // Byte shuffle by record (Blosc's typesize is at most 255; larger records unshuffled),
  // level 1, one thread: the caller's threads pack frames side by side.
  const int type = record_bytes <= 255 ? static_cast<int>(record_bytes) : 1;
  const int packed = blosc_compress_ctx(1, BLOSC_SHUFFLE, static_cast<std::size_t>(type), raw_bytes, raw,
                                        out.data() + at + kHeader, raw_bytes + BLOSC_MAX_OVERHEAD, "lz4", 0, 1);
  if (packed <= 0) throw InternalError("blosc_compress_ctx failed");
  const std::uint32_t h[2] = {static_cast<std::uint32_t>(raw_bytes), static_cast<std::uint32_t>(packed)};
  std::memcpy(out.data() + at, h, kHeader);
  out.resize(at + kHeader + static_cast<std::size_t>(packed));
}

void unpack(const char* packed, std::size_t packed_bytes, void* raw, std::size_t raw_bytes, const std::string& path) {
  std::size_t nbytes = 0, cbytes = 0, block = 0;
  blosc_cbuffer_sizes(packed, &nbytes, &cbytes, &block);
  if (nbytes != raw_bytes || cbytes != packed_bytes ||
      blosc_decompress_ctx(packed, raw, raw_bytes, 1) != static_cast<int>(raw_bytes))
    throw IoError(path + ": a packed run's frame does not unpack");
}

}  // namespace metro::packing
