#pragma once
// A streaming binary little-endian PLY writer whose header says exactly what the body
// holds (vcglib's, by contrast, declares types its body does not use): vertices with
// float or double coordinates and optional colour and quality, faces with an int index
// list and optional per-face texture coordinates (MeshLab's `texcoord`, `texnumber`).

#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "metro/core/error.h"
#include "metro/core/temp_dir.h"
#include "metro/core/vec.h"

namespace metro::detail {

struct PlyLayout {
  bool double_coords = false;
  bool color = false;
  bool quality = false;
  bool texcoords = false;  // 6 floats per triangle
  bool texnumber = false;  // int per face
  std::vector<std::string> comments;
};

class PlyWriter {
public:
  PlyWriter(const std::string& path, const PlyLayout& layout, std::uint64_t vertices, std::uint64_t faces)
      : path_(path), part_(path + ".part"), layout_(layout), fd_(open_for_write(part_, true)) {
    std::string h = "ply\nformat binary_little_endian 1.0\ncomment written by metro\n";
    for (const auto& c : layout.comments) h += "comment " + c + "\n";
    const char* t = layout.double_coords ? "double" : "float";
    h += "element vertex " + std::to_string(vertices) + "\nproperty " + t + " x\nproperty " + t + " y\nproperty " + t + " z\n";
    if (layout.color) h += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
    if (layout.quality) h += "property float quality\n";
    h += "element face " + std::to_string(faces) + "\nproperty list uchar int vertex_indices\n";
    if (layout.texcoords) h += "property list uchar float texcoord\n";
    if (layout.texnumber) h += "property int texnumber\n";
    h += "end_header\n";
    put(h.data(), h.size());
  }
  ~PlyWriter() {
    if (fd_ >= 0) {
      ::close(fd_);
      remove_tree(part_);  // abandoned: never leave a file that looks complete
    }
  }

  void vertex(const Vec3& p, const std::uint8_t* rgb = nullptr, float quality = 0) {
    if (layout_.double_coords) {
      double c[3] = {p.x, p.y, p.z};
      put(c, sizeof c);
    } else {
      float c[3] = {static_cast<float>(p.x), static_cast<float>(p.y), static_cast<float>(p.z)};
      put(c, sizeof c);
    }
    static const std::uint8_t grey[3] = {128, 128, 128};
    if (layout_.color) put(rgb ? rgb : grey, 3);
    if (layout_.quality) put(&quality, 4);
  }
  void face(const std::uint32_t v[3], const float* uv = nullptr, std::int32_t texnumber = 0) {
    unsigned char n = 3;
    put(&n, 1);
    std::int32_t idx[3] = {static_cast<std::int32_t>(v[0]), static_cast<std::int32_t>(v[1]), static_cast<std::int32_t>(v[2])};
    put(idx, sizeof idx);
    if (layout_.texcoords) {
      static const float zero[6] = {0, 0, 0, 0, 0, 0};
      unsigned char m = 6;
      put(&m, 1);
      put(uv ? uv : zero, 6 * sizeof(float));
    }
    if (layout_.texnumber) put(&texnumber, 4);
  }
  void close() {
    flush();
    int fd = fd_;
    fd_ = -1;
    close_fd(fd, part_);
    rename_file(part_, path_);
  }

private:
  void put(const void* p, std::size_t n) {
    const char* c = static_cast<const char*>(p);
    buf_.insert(buf_.end(), c, c + n);
    if (buf_.size() >= (std::size_t(1) << 20)) flush();
  }
  void flush() {
    if (!buf_.empty()) write_all(fd_, buf_.data(), buf_.size(), part_);
    buf_.clear();
  }
  std::string path_, part_;
  PlyLayout layout_;
  int fd_;
  std::vector<char> buf_;
};

}  // namespace metro::detail
