#pragma once
// A streaming RGB PNG writer (libpng): rows are written one at a time, so that an image
// never has to be held whole. Write failures throw IoError naming the file.

#include <cstdint>
#include <cstdio>
#include <string>

namespace metro::detail {

class PngWriter {
public:
  // Opens `path` (written as `path.part`, renamed by close()) for a width x height image.
  PngWriter(const std::string& path, std::uint32_t width, std::uint32_t height);
  ~PngWriter();
  PngWriter(const PngWriter&) = delete;
  PngWriter& operator=(const PngWriter&) = delete;

  // One row of 3 * width bytes, top to bottom.
  void row(const std::uint8_t* rgb);
  // After the height-th row.
  void close();
  std::uint32_t rows_written() const { return rows_; }

private:
  struct State;
  std::string path_, part_;
  std::uint32_t height_, rows_ = 0;
  State* s_ = nullptr;
};

}  // namespace metro::detail
