// A mesh placed by a 4 x 4 matrix as it is read (mesh_reader.h, Transform).

#include <cmath>
#include <sstream>

#include "metro/core/error.h"
#include "metro/core/json.h"
#include "metro/core/parse_number.h"
#include "metro/io/mesh_reader.h"

namespace metro {

bool Transform::identity() const { return m == Transform().m; }

double Transform::determinant() const {
  return m[0] * (m[5] * m[10] - m[6] * m[9]) - m[1] * (m[4] * m[10] - m[6] * m[8]) +
         m[2] * (m[4] * m[9] - m[5] * m[8]);
}

Vec3 Transform::apply(const Vec3& p) const {
  return {m[0] * p.x + m[1] * p.y + m[2] * p.z + m[3], m[4] * p.x + m[5] * p.y + m[6] * p.z + m[7],
          m[8] * p.x + m[9] * p.y + m[10] * p.z + m[11]};
}

Transform Transform::parse(const std::string& text, const std::string& what) {
  std::string t = text;
  for (char& c : t)
    if (c == ',' || c == '\t' || c == '\n' || c == '\r') c = ' ';
  std::istringstream in(t);
  std::vector<double> v;
  for (std::string w; in >> w;) {
    double x;
    if (!parse_double(w, x) || !std::isfinite(x))
      throw UsageError(what + ": \"" + w.substr(0, 40) +
                       "\" is not a finite number (a matrix is 16 numbers, row-major)");
    v.push_back(x);
  }
  if (v.size() != 16)
    throw UsageError(what + ": " + std::to_string(v.size()) + " numbers, not the 16 of a 4 x 4 matrix (row-major)");
  Transform r;
  std::copy(v.begin(), v.end(), r.m.begin());
  if (r.m[12] != 0 || r.m[13] != 0 || r.m[14] != 0 || r.m[15] != 1)
    throw UsageError(what + ": the last row is not 0 0 0 1 (a projective matrix; metro takes affine ones)");
  if (!(std::fabs(r.determinant()) > 0)) throw UsageError(what + ": the matrix is singular (it flattens the mesh)");
  return r;
}

std::string Transform::to_string() const {
  std::string s;
  for (std::size_t k = 0; k < 16; ++k) s += (k ? " " : "") + format_double(m[k]);
  return s;
}

const Transform* ReadOptions::transform_of(const std::string& path) const {
  for (const auto& [p, t] : transforms)
    if (p == path && !t.identity()) return &t;
  return nullptr;
}

namespace {

class TransformedReader final : public MeshReader {
public:
  TransformedReader(std::unique_ptr<MeshReader> inner, const Transform& t)
      : MeshReader(inner->path(), inner->format()), inner_(std::move(inner)), t_(t), mirror_(t.determinant() < 0) {
    soup_ = inner_->soup();
    declared_float_ = false;  // transformed coordinates are doubles, whatever the file's
  }
  bool next(MeshChunk& chunk, std::size_t max_items) override {
    begin_chunk(chunk);
    const bool more = inner_->next(chunk, max_items);
    for (std::size_t i = 0; i < chunk.vertices.size(); ++i) {
      Vec3& p = chunk.vertices[i];
      p = t_.apply(p);
      if (!in_range(p))
        throw InputError(path_ + ": vertex " + std::to_string(chunk.first_vertex + i) + ", transformed, has " +
                         coordinate_problem(p));
    }
    for (Triangle& tri : chunk.soup) {
      for (Vec3& p : tri) p = t_.apply(p);
      if (mirror_) std::swap(tri[1], tri[2]);
    }
    if (mirror_)
      for (Face& f : chunk.faces) std::swap(f[1], f[2]);
    end_chunk(chunk);
    return more;
  }
  std::uint64_t declared_faces() const override { return inner_->declared_faces(); }
  std::uint64_t declared_vertices() const override { return inner_->declared_vertices(); }
  std::uint64_t bytes_read() const override { return inner_->bytes_read(); }
  std::uint64_t bytes_total() const override { return inner_->bytes_total(); }

private:
  std::unique_ptr<MeshReader> inner_;
  Transform t_;
  bool mirror_;
};

}  // namespace

namespace detail {
std::unique_ptr<MeshReader> transformed(std::unique_ptr<MeshReader> inner, const Transform& t) {
  return std::make_unique<TransformedReader>(std::move(inner), t);
}
}  // namespace detail

}  // namespace metro
