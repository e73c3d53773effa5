#pragma once
// The dereference of a soup (ingest.cpp's second pass): its corners, sorted by position,
// welded into vertices. Private to the ingest stage.

#include <cstdint>
#include <functional>
#include <limits>
#include <string>

#include "metro/core/error.h"
#include "metro/core/vec.h"
#include "metro/ingest/external_sort.h"
#include "metro/ingest/record_file.h"
#include "ingest/face_corners.h"
#include "ingest/ingest_records.h"
#include "ingest/sphere_fit.h"

namespace metro::detail {

// The corners of a finished sort by position: corners with equal positions become one
// vertex, numbered in position order; the vertices to the vertex file `vertex_path` (in
// that order), into `box` and the sphere's extremes, and each corner with its vertex's
// number and coordinates to `deref`. `path` names the file in errors; progress(corners
// done) now and then. Returns the number of vertices.
template <class T>
std::uint64_t weld_soup(ExternalSorter<WeldRec>& weld, ExternalSorter<DerefRec<T>>& deref, const std::string& path,
                        const std::string& vertex_path, Box3& box, SphereFit& sphere,
                        const std::function<void(std::uint64_t)>& progress) {
  RecordWriter<Vec3> vw(vertex_path, std::size_t(1) << 20);
  WeldRec w;
  std::uint64_t id = 0, done = 0;
  bool have = false;
  Vec3 last;
  while (weld.next(w)) {
    Vec3 p{w.p[0], w.p[1], w.p[2]};
    if (!have || p != last) {
      if (have) ++id;
      if (id > std::numeric_limits<std::uint32_t>::max()) throw InputError(path + ": more than 4294967295 vertices");
      have = true;
      last = p;
      vw.push(p);
      box.add(p);
      sphere.extremes(p, id);
    }
    deref.push(deref_record<T>(w.fc, static_cast<std::uint32_t>(id), p));
    if ((++done & 0xfffff) == 0) progress(done);
  }
  vw.close();
  return have ? id + 1 : 0;
}

}  // namespace metro::detail
