#pragma once
// The columns of a comparison's samples, one type from the sampler to the run file and
// back: position (float32 x 3), signed distance, weight, face id, raster (i, j) per
// sample; and per pivot face with samples its aggregates (sum |e| w, sum w, max |e|,
// count). Column and ColumnSet choose which a reader wants.

#include <cstdint>
#include <vector>

namespace metro {

enum class Column : unsigned { position = 1, distance = 2, weight = 4, face = 8, raster = 16, flag = 32 };

// A sample's flag bits (--max-distance, --ignore-boundary): counted apart, in no figure.
enum SampleFlag : std::uint8_t {
  kFlagBeyond = 1,      // farther than --max-distance
  kFlagOnBoundary = 2,  // its nearest point on a boundary edge of the other mesh
};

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
  std::vector<std::uint8_t> flag;    // SampleFlag bits, in a run that counts samples apart (else empty)
  // Bytes of one sample's row, in memory and in the run file.
  static constexpr std::size_t kRowBytes = 12 + 8 + 8 + 8 + 8;

  std::uint64_t size() const { return distance.size(); }
  void append(const SampleColumns& o) {
    append_to(position, o.position);
    append_to(distance, o.distance);
    append_to(weight, o.weight);
    append_to(face, o.face);
    append_to(raster, o.raster);
    append_to(flag, o.flag);
  }
};

// A flagged sample's class, as the report counts it: beyond if it is beyond (wherever its
// nearest point), else on the boundary.
inline std::uint8_t flag_class(std::uint8_t f) { return (f & kFlagBeyond) ? std::uint8_t(kFlagBeyond) : f; }

// Of the n rows read, keeps those unflagged or of a class in `include` (SampleFlag bits),
// in order, in every column read; all n when there are no flags. Returns the rows kept.
inline std::size_t keep_included(SampleColumns& c, std::size_t n, std::uint8_t include) {
  if (c.flag.empty()) return n;
  std::size_t k = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (flag_class(c.flag[i]) & ~include & 0xff) continue;
    if (!c.position.empty())
      for (int a = 0; a < 3; ++a) c.position[3 * k + a] = c.position[3 * i + a];
    if (!c.distance.empty()) c.distance[k] = c.distance[i];
    if (!c.weight.empty()) c.weight[k] = c.weight[i];
    if (!c.face.empty()) c.face[k] = c.face[i];
    if (!c.raster.empty()) c.raster[2 * k] = c.raster[2 * i], c.raster[2 * k + 1] = c.raster[2 * i + 1];
    c.flag[k++] = c.flag[i];
  }
  if (!c.position.empty()) c.position.resize(3 * k);
  if (!c.distance.empty()) c.distance.resize(k);
  if (!c.weight.empty()) c.weight.resize(k);
  if (!c.face.empty()) c.face.resize(k);
  if (!c.raster.empty()) c.raster.resize(2 * k);
  c.flag.resize(k);
  return k;
}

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
