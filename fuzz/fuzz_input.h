#pragma once
// What the harnesses share: a scratch directory for the process, and the input's bytes
// written to a file of it (metro's readers read files).

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "metro/core/temp_dir.h"

namespace metro::fuzz {

inline TempDir& scratch() {
  static TempDir dir("", "metro-fuzz");
  return dir;
}

// The bytes as the file `name` of the scratch directory; its path.
inline std::string write_input(const std::string& name, const std::uint8_t* data, std::size_t size) {
  const std::string path = scratch().file(name);
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) std::abort();
  if (size && std::fwrite(data, 1, size, f) != size) std::abort();
  std::fclose(f);
  return path;
}

}  // namespace metro::fuzz
