#pragma once
// The columns of a comparison's samples, one type from the sampler to the run file and
// back: position (float32 x 3), signed distance, weight, face id, raster (i, j) per
// sample; and per pivot face with samples its aggregates (sum |e| w, sum w, max |e|,
// count). Column and ColumnSet choose which a reader wants.

#include <cstdint>
#include <vector>

namespace metro {

enum class Column : unsigned { position = 1, distance = 2, weight = 4, face = 8, raster = 16 };

class ColumnSet {
public:
  constexpr ColumnSet() = default;
  constexpr ColumnSet(Column c) : bits_(static_cast<unsigned>(c)) {}  // NOLINT: a set of one
  constexpr ColumnSet operator|(ColumnSet o) const { return ColumnSet(bits_ | o.bits_); }
  constexpr bool has(Column c) const { return (bits_ & static_cast<unsigned>(c)) != 0; }

private:
  constexpr explicit ColumnSet(unsigned bits) : bits_(bits) {}
  unsigned bits_ = 0;
};
constexpr ColumnSet operator|(Column a, Column b) { return ColumnSet(a) | ColumnSet(b); }

template <class T>
void append_to(std::vector<T>& to, const std::vector<T>& from) {
  to.insert(to.end(), from.begin(), from.end());
}

struct SampleColumns {
  std::vector<float> position;       // 3 per sample
  std::vector<double> distance;      // signed
  std::vector<double> weight;
  std::vector<std::uint64_t> face;
  std::vector<std::int32_t> raster;  // 2 per sample (i, j); -1, -1 for -r
  // Bytes of one sample's row, in memory and in the run file.
  static constexpr std::size_t kRowBytes = 12 + 8 + 8 + 8 + 8;

  std::uint64_t size() const { return distance.size(); }
  void append(const SampleColumns& o) {
    append_to(position, o.position);
    append_to(distance, o.distance);
    append_to(weight, o.weight);
    append_to(face, o.face);
    append_to(raster, o.raster);
  }
};

struct FaceColumns {
  std::vector<std::uint64_t> face;
  // sum |e| w, sum w, the largest |e| evaluated on the face (samples, and with bounds the
  // bound's points), its certified upper bound (0 without bounds)
  std::vector<double> sum, weight, max, upper;
  std::vector<std::uint32_t> count;
  static constexpr std::size_t kRowBytes = 8 + 8 + 8 + 8 + 8 + 4;

  std::uint64_t size() const { return face.size(); }
  void add(std::uint64_t f, double s, double w, double m, std::uint32_t c, double u) {
    face.push_back(f);
    sum.push_back(s);
    weight.push_back(w);
    max.push_back(m);
    count.push_back(c);
    upper.push_back(u);
  }
  void append(const FaceColumns& o) {
    append_to(face, o.face);
    append_to(sum, o.sum);
    append_to(weight, o.weight);
    append_to(max, o.max);
    append_to(upper, o.upper);
    append_to(count, o.count);
  }
};

}  // namespace metro
