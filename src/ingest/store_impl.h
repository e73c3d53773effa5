#pragma once
// The triangle stores the ingest writes (in memory, or a file of records in Morton order)
// and open_store reopens: private to the ingest stage.

#include <algorithm>
#include <cstring>
#include <string>
#include <type_traits>
#include <vector>

#include "metro/ingest/record_file.h"
#include "metro/ingest/triangle_store.h"

namespace metro::detail {

#pragma pack(push, 1)
template <class T>
struct SoupRec {  // a stored triangle, by Morton key
  std::uint64_t key;
  std::uint32_t face;
  T p[9];
  bool operator<(const SoupRec& o) const { return key != o.key ? key < o.key : face < o.face; }
};
#pragma pack(pop)

// A stored triangle in the store's file: the sort's record less its key, which only the
// sort needs (the file is in the key's order).
#pragma pack(push, 1)
template <class T>
struct StoreRec {
  std::uint32_t face;
  T p[9];
};
#pragma pack(pop)

template <class T>
StoreRec<T> store_record(const SoupRec<T>& r) {
  StoreRec<T> s;
  s.face = r.face;
  std::memcpy(s.p, r.p, sizeof s.p);
  return s;
}

template <class T>
std::uint64_t radix_key(const SoupRec<T>& r) {  // (radix_sort.h)
  return r.key;
}

template <class R>
void to_stored(const R& r, StoredTriangle& t) {
  t.face = r.face;
  for (int k = 0; k < 3; ++k) t.v[k] = {static_cast<double>(r.p[3 * k]), static_cast<double>(r.p[3 * k + 1]), static_cast<double>(r.p[3 * k + 2])};
}

template <class T>
class MemoryStore final : public TriangleStore {
public:
  explicit MemoryStore(std::vector<SoupRec<T>> recs) : recs_(std::move(recs)) {}
  std::uint64_t size() const override { return recs_.size(); }
  void read(std::uint64_t first, std::size_t n, std::vector<StoredTriangle>& out) const override {
    out.resize(n);
    for (std::size_t i = 0; i < n; ++i) to_stored(recs_[first + i], out[i]);
  }
  bool in_memory() const override { return true; }
  std::uint64_t memory_bytes() const override { return recs_.capacity() * sizeof(SoupRec<T>); }
  bool float_coords() const override { return std::is_same_v<T, float>; }
  std::string path() const override { return ""; }

private:
  std::vector<SoupRec<T>> recs_;
};

template <class T>
class FileStore final : public TriangleStore {
public:
  explicit FileStore(const std::string& path) : file_(path) {}
  std::uint64_t size() const override { return file_.size(); }
  void read(std::uint64_t first, std::size_t n, std::vector<StoredTriangle>& out) const override {
    std::vector<StoreRec<T>> buf(std::min<std::size_t>(n, 8192));
    out.resize(n);
    for (std::size_t done = 0; done < n;) {
      std::size_t k = std::min(buf.size(), n - done);
      file_.read(first + done, k, buf.data());
      for (std::size_t i = 0; i < k; ++i) to_stored(buf[i], out[done + i]);
      done += k;
    }
  }
  bool in_memory() const override { return false; }
  std::uint64_t memory_bytes() const override { return 0; }
  bool float_coords() const override { return std::is_same_v<T, float>; }
  std::string path() const override { return file_.path(); }

private:
  RecordFile<StoreRec<T>> file_;
};

// The store's file at `path` from the soup's finished sort (written to path.part, then
// renamed); progress(faces done) now and then.
template <class T, class Sorter, class Progress>
void write_store(Sorter& soup, const std::string& path, const Progress& progress) {
  const std::string part = path + ".part";
  {
    RecordWriter<StoreRec<T>> w(part, std::size_t(4) << 20);
    SoupRec<T> r;
    std::uint64_t done = 0;
    while (soup.next(r)) {
      w.push(store_record(r));
      if ((++done & 0xfffff) == 0) progress(done);
    }
    w.close();
  }
  rename_file(part, path);
}

}  // namespace metro::detail
