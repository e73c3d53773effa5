#include "metro/ingest/ingest.h"

#include <oneapi/tbb/blocked_range.h>
#include <oneapi/tbb/enumerable_thread_specific.h>
#include <oneapi/tbb/parallel_for.h>
#include <oneapi/tbb/parallel_pipeline.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <optional>
#include <type_traits>

#include "metro/accumulate/exact_sum.h"
#include "metro/ingest/external_sort.h"
#include "metro/io/mesh_reader.h"
#include "metro/io/read_ahead.h"
#include "metro/core/timer.h"
#include "metro/ingest/record_file.h"
#include "metro/ingest/union_find.h"
#include "ingest/face_corners.h"
#include "ingest/ingest_records.h"
#include "ingest/ingest_shares.h"
#include "ingest/soup_weld.h"
#include "ingest/sphere_fit.h"
#include "ingest/star_window.h"
#include "ingest/store_impl.h"
#include "ingest/topology.h"
#include "ingest/vertex_ranges.h"
#include "ingest/vertex_window.h"

namespace metro {

namespace {

using namespace detail;

constexpr std::uint64_t kMaxFaces = 0x7ffffffeull;  // the parity union-find's limit

bool float_exact(double x) { return static_cast<double>(static_cast<float>(x)) == x; }

double canonical(double x) { return x == 0.0 ? 0.0 : x; }

// ---- the ingest proper ----
class Ingest {
public:
  Ingest(const std::string& path, const IngestOptions& o, TempDir& scratch, const Control& c)
      : path_(path), opt_(o), tmp_(scratch), ctl_(c), M_(static_cast<double>(o.memory_bytes)) {}

  // The first passes only: triangles in face order, to `visit`.
  void stream(const FaceVisitor& visit) {
    auto reader = open_mesh(path_);
    soup_input_ = reader->soup();
    read_pass(*reader);
    reader.reset();
    read_window_.reset();
    if (all_float_) stream_faces_as<float>(visit);
    else stream_faces_as<double>(visit);
    remove_tree(vertex_path_);
  }

  IngestResult run() {
    auto reader = open_mesh(path_);
    stats_.file = path_;
    stats_.format = format_name(reader->format());
    stats_.crease_angle = opt_.crease_angle;
    soup_input_ = reader->soup();
    read_pass(*reader);
    reader.reset();
    timing_.decode = lap();
    stats_.float_coordinates = all_float_;
    if (all_float_) return finish<float>();
    return finish<double>();
  }

private:
  std::size_t share(double f) const { return static_cast<std::size_t>(M_ * f); }
  // An external sort of the ingest, in the share f: spilling by halves once it has
  // spilled whole (external_sort.h).
  template <class R>
  std::unique_ptr<ExternalSorter<R>> sorter(double f, const char* name) {
    auto s = std::make_unique<ExternalSorter<R>>(share(f), tmp_, name);
    s->spill_by_halves(true);
    return s;
  }

  // Pass 1: the file, once. Vertices to a file; an indexed mesh's faces to the spool, with
  // their corners in the vertex window marked referenced, and the others to a sort (until
  // it would spill: then to none, for pass 2's vertex ranges); a soup's corners to a sort.
  void read_pass(MeshReader& reader) {
    vertex_path_ = tmp_.unique("vertices");
    RecordWriter<Vec3> vertices(vertex_path_, std::size_t(1) << 20);
    std::uint64_t written = 0, flushed = 0;
    std::unique_ptr<VertexWindow> window;
    if (soup_input_) {
      weld_ = sorter<WeldRec>(Shares::read_sort, "weld");
    } else {
      corners_ = sorter<CornerRec>(Shares::read_sort, "corners");
      faces_spool_ = std::make_unique<Spool<FaceRec>>(share(Shares::spool), tmp_, "faces");
      faces_spool_->reserve(reader.declared_faces());
      window = std::make_unique<VertexWindow>(vertex_path_, window_vertices());
      star_window_ = opt_.star_window ? opt_.star_window
                                      : StarWindow::window_for(share(Shares::star_window), window_vertices());
    }
    MeshChunk chunk;
    ctl_.begin("reading " + path_, reader.bytes_total(), "bytes");
    // The next chunk decoded while this one is worked on, when a second chunk (at most
    // kReadChunk soup triangles, 4.7 MB) is at most 1% of the budget.
    ReadAhead chunks(reader, kReadChunk, opt_.memory_bytes >= 100 * kReadChunk * sizeof(Triangle));
    while (chunks.next(chunk)) {
      for (const Vec3& v : chunk.vertices) {
        all_float_ = all_float_ && float_exact(v.x) && float_exact(v.y) && float_exact(v.z);
        all_box_.add(v);
        vertices.push(v);
      }
      written += chunk.vertices.size();
      if (!chunk.faces.empty() && flushed < written) {
        vertices.flush();  // for the window to read
        flushed = written;
        window->set_available(flushed);
        referenced_.resize((flushed + 63) / 64, 0);
        nonlocal_.resize(referenced_.size(), 0);
        firsts_.grow(flushed);
      }
      for (std::size_t i = 0; i < chunk.faces.size(); ++i) {
        const Face& f = chunk.faces[i];
        firsts_.prefetch(chunk.faces, i, flushed);
        std::uint64_t id = next_face();
        FaceRec r{{f[0], f[1], f[2]}, 0};
        firsts_.mark(r, flushed);
        for (int k = 0; k < 3; ++k) {
          Vec3 p;
          // (a vertex the file has not given yet, as when faces come first: sorted)
          if (f[k] < flushed && window->find(f[k], p)) {
            r.in_window |= static_cast<std::uint8_t>(1u << k);
            reference(f[k], p);
            ++timing_.corners_in_window;
            const std::uint64_t lag = window->front() - 1 - f[k];  // (behind the front)
            if (lag >= star_window_) mark_nonlocal(f[k]);
            else lag_max_ = std::max(lag_max_, lag);
          } else {
            // (the corners' sort about to spill: the vertex ranges instead, vertex_ranges.h)
            if (corners_ && corners_->full_before_spill() && !opt_.no_vertex_ranges &&
                ranges_for(written, range_bytes(), sizeof(Vec3)) <= kMaxRanges)
              corners_.reset();
            if (corners_) corners_->push({f[k], 3 * id + static_cast<std::uint64_t>(k)});
            ++outside_;
          }
        }
        faces_spool_->push(r);
      }
      for (const Triangle& t : chunk.soup) {
        std::uint64_t id = next_face();
        for (int k = 0; k < 3; ++k) {
          all_float_ = all_float_ && float_exact(t[k].x) && float_exact(t[k].y) && float_exact(t[k].z);
          all_box_.add(t[k]);
          weld_->push({{canonical(t[k].x), canonical(t[k].y), canonical(t[k].z)}, 3 * id + static_cast<std::uint64_t>(k)});
        }
      }
      ctl_.update(chunks.bytes_read());
      ctl_.check();
    }
    ctl_.end();
    vertices.close();
    stats_.vertices = reader.vertices_read();
    if (window) window->set_available(stats_.vertices);
    read_window_ = std::move(window);
  }

  // Whether the stars are made in memory (star_pass): their faces and positions fit the
  // stars' share. (An indexed mesh's vertex count is known after the first pass, a soup's
  // after the second.)
  bool stars_fit() const {
    return !opt_.force_sorted_stars && !ingest_sorts_stars(faces_, stats_.vertices, opt_.memory_bytes);
  }

  // The window's vertices: its ring (the window and a block read ahead, a power of two)
  // within the window's share, and at least two blocks.
  std::size_t window_vertices() const {
    std::size_t ring = 2 * VertexWindow::kBlock;
    while (2 * ring * sizeof(Vec3) <= share(Shares::window)) ring *= 2;
    return ring - VertexWindow::kBlock;
  }

  // A corner's vertex p (index v), the first time: referenced, in the box and the sphere's
  // extremes (all the same in any order).
  void reference(std::uint32_t v, const Vec3& p) {
    std::uint64_t& word = referenced_[v >> 6];
    const std::uint64_t bit = std::uint64_t(1) << (v & 63);
    if (word & bit) return;
    word |= bit;
    ++referenced_count_;
    ref_box_.add(p);
    sphere_.extremes(p, v);
  }

  std::uint64_t next_face() {
    if (faces_ == kMaxFaces) throw InputError(path_ + ": more than " + std::to_string(kMaxFaces) + " triangles");
    return faces_++;
  }

  template <class T>
  void stream_faces_as(const FaceVisitor& visit) {
    stats_.faces = faces_;
    auto deref = sorter<DerefRec<T>>(by_ranges() ? 0.0 : Shares::deref_sort, "deref");
    join_pass<T>(*deref);
    deref->finish(share(Shares::deref_merge));
    FaceCorners<T> corners(faces_spool_.get(), vertex_path_, window_vertices(), stats_.vertices, *deref, nullptr, true,
                           ranges<T>().get());
    DerefRec<T> r[3];
    for (std::uint64_t f = 0; f < faces_; ++f) {
      Face v;
      Triangle t;
      for (int k = 0; k < 3; ++k) {
        if (!corners.next(r[k]) || r[k].fc != 3 * f + static_cast<std::uint64_t>(k))
          throw InternalError("corner records out of order");
        v[k] = soup_input_ ? static_cast<std::uint32_t>(3 * f + static_cast<std::uint64_t>(k)) : r[k].v;
        t[k] = {static_cast<double>(r[k].p[0]), static_cast<double>(r[k].p[1]), static_cast<double>(r[k].p[2])};
      }
      visit(static_cast<std::uint32_t>(f), v, t);
      if ((f & 0xffff) == 0) ctl_.check();
    }
  }

  template <class T>
  IngestResult finish() {
    stats_.faces = faces_;
    // The first pass's window is kept for the stars in memory, whose positions it may hold.
    if (!stars_fit()) read_window_.reset();
    auto deref = sorter<DerefRec<T>>(by_ranges() ? 0.0 : Shares::deref_sort, "deref");
    renumbered_ = by_ranges() && firsts_.complete() && !opt_.no_renumbering && !stars_fit();
    join_pass<T>(*deref);
    stars_in_memory_ = stars_fit();  // else sorted
    sphere_pass();
    if (renumbered_) remove_tree(vertex_path_), vertex_path_ = tmp_.unique("vertices");  // (the faces' pass's)
    timing_.dereference = lap();
    face_pass<T>(*deref);
    deref.reset();
    ranges<T>().reset();
    faces_spool_.reset();
    if (stars_in_memory_) remove_tree(vertex_path_);  // (its last reader: the faces' window)
    timing_.faces = lap();
    star_pass();
    remove_tree(vertex_path_);  // (else its last reader: the feature lengths)
    duplicate_pass();
    timing_.edges = lap();
    union_pass();
    timing_.components = lap();
    IngestResult r;
    if (opt_.build_store) {
      r.store = store_pass<T>();
      r.store->set_order_frame(all_box_);
    }
    soup_float_.reset();
    soup_double_.reset();
    finalize();
    timing_.store = lap();
    r.stats = stats_;
    r.timing = timing_;
    return r;
  }

  // Pass 2: every corner gets its vertex's coordinates (indexed input: merge-join with the
  // vertex file, or by ranges of vertices if the corners' sort would have spilled,
  // vertex_ranges.h; soup: corners with equal positions become one vertex).
  template <class T>
  void join_pass(ExternalSorter<DerefRec<T>>& deref) {
    firsts_.release();
    ctl_.begin("joining corners with vertices", soup_input_ ? 3 * faces_ : outside_, "corners");
    std::uint64_t done = 0;
    if (!soup_input_) {
      referenced_.resize((stats_.vertices + 63) / 64, 0);
      nonlocal_.resize(referenced_.size(), 0);
      if (!corners_) {
        if (renumbered_) std::fill(nonlocal_.begin(), nonlocal_.end(), 0), lag_max_ = 0;  // (found again)
        renumbering_ = {star_window_, &nonlocal_, 0, {}};
        auto& r = ranges<T>() = std::make_unique<VertexRanges<T>>(stats_.vertices, range_bytes(), tmp_, vertex_path_,
                                                                  renumbered_ ? &renumbering_ : nullptr);
        timing_.vertex_ranges = r->count();
        r->dereference(
            *faces_spool_, share(Shares::deref_merge),
            [&](std::uint32_t v, const Vec3& q) {
              reference(v, q);
              if (!renumbered_) mark_nonlocal(v);
            },
            [&](std::uint64_t corners) { tick(done += corners); });
        lag_max_ = std::max(lag_max_, renumbering_.lag_max);
      } else {
        corners_->finish(share(Shares::join_merge));
      }
      RecordReader<Vec3> vr(vertex_path_, std::size_t(1) << 20);
      std::int64_t vi = -1;
      Vec3 p;
      CornerRec c;
      while (corners_ && corners_->next(c)) {
        while (vi < static_cast<std::int64_t>(c.v)) {
          if (!vr.next(p)) throw IoError(vertex_path_ + ": vertex file shorter than expected");
          ++vi;
        }
        reference(c.v, p);
        mark_nonlocal(c.v);
        deref.push(deref_record<T>(c.fc, c.v, p));
        if ((++done & 0xfffff) == 0) tick(done);
      }
      corners_.reset();
      faces_spool_->finish();
      stats_.unreferenced_vertices = stats_.vertices - referenced_count_;
    } else {
      weld_->finish(share(Shares::join_merge));
      // Welded vertices replace the (empty) vertex file, in position order.
      stats_.vertices = weld_soup<T>(*weld_, deref, path_, vertex_path_, ref_box_, sphere_, progress());
      weld_.reset();
      stats_.unreferenced_vertices = 0;
    }
    ctl_.end();
  }

  // Pass 3: faces in file order with their corners: area, volume, degenerate faces, and the
  // records of the topology sorts and of the store (face_records, topology.h). Blocks of
  // kFaceBlock faces through a pipeline: their corners read in order, their records made on
  // any thread (each face's into its own slot; the sums exact, so in any order), then pushed
  // in face order.
  static constexpr std::size_t kFaceBlock = 4096, kFaceTokens = 4;  // faces a block; blocks in flight (0.9-1.3 MB each)

  template <class T>
  void face_pass(ExternalSorter<DerefRec<T>>& deref) {
    deref.finish(share(Shares::deref_merge));
    if (stars_in_memory_) {
      star_faces_.resize(faces_);  // (star_pos_: from the sphere's pass)
    } else if (use_star_window()) {
      stars_ = sorter<StarRec>(
          Shares::star_sort - Shares::star_window - Shares::window_pairs - Shares::window_features, "stars");
      unions_ = std::make_unique<FaceUnions>(faces_, share(Shares::window_pairs / 2), tmp_);
      const std::size_t bytes = opt_.star_window_bytes ? opt_.star_window_bytes : share(Shares::star_window);
      auto hand_over = [this](StarSums& part) { take_part(part, Shares::window_features, true); };
      star_window_obj_ = std::make_unique<StarWindow>(lag_max_, bytes, nonlocal_, cos_crease(), *stars_, hand_over);
    } else {
      stars_ = sorter<StarRec>(Shares::star_sort, "stars");
    }
    dups_ = sorter<DupRec>(Shares::dup_sort, "dups");
    if (opt_.build_store) soup<T>() = sorter<SoupRec<T>>(Shares::soup_sort, "store");
    ExternalSorter<SoupRec<T>>* soup = this->soup<T>().get();
    const Vec3 origin = all_box_.empty() ? Vec3{} : all_box_.center();
    tbb::enumerable_thread_specific<FaceSums> sums;
    if (stars_in_memory_ && !soup && faces_spool_ && faces_spool_->in_memory() &&
        timing_.corners_in_window == 3 * faces_)
      face_pass_direct<T>(origin, sums);
    else
      face_pass_pipeline<T>(deref, origin, soup, sums);
    if (star_window_obj_) star_window_obj_->finish();  // (its figures: star_pass)
    std::vector<std::uint64_t>().swap(nonlocal_);
    ExactSum area2, volume6;
    for (const FaceSums& t : sums) {
      area2.add(t.area2);
      volume6.add(t.volume6);
      stats_.degenerate_faces += t.degenerate;
    }
    stats_.area = 0.5 * area2.value();
    volume_ = volume6.value() / 6.0;
  }

  // Pass 3 with everything in memory (faces_in_memory, face_corners.h).
  template <class T>
  void face_pass_direct(const Vec3& origin, tbb::enumerable_thread_specific<FaceSums>& sums) {
    std::vector<DupRec> dups;
    ctl_.begin("faces", faces_, "faces");
    faces_in_memory<T>(faces_spool_->memory(), faces_, positions_, origin, all_box_, star_faces_.data(), sums, dups,
                       progress());
    ctl_.end();
    for (const DupRec& d : dups) dups_->push(d);
  }

  // Pass 3 through a pipeline of blocks (face_pass).
  template <class T>
  void face_pass_pipeline(ExternalSorter<DerefRec<T>>& deref, const Vec3& origin, ExternalSorter<SoupRec<T>>* soup,
                          tbb::enumerable_thread_specific<FaceSums>& sums) {
    // (the sorted stars' feature lengths read the vertex file after this pass: star_pass)
    std::optional<RecordWriter<Vec3>> renumbered;
    if (renumbered_) renumbered.emplace(vertex_path_, std::size_t(1) << 20);
    FaceCorners<T> source(faces_spool_.get(), vertex_path_, window_vertices(), stats_.vertices, deref,
                          stars_in_memory_ ? positions_ : nullptr, stars_in_memory_, ranges<T>().get(),
                          renumbered ? &*renumbered : nullptr);
    // A pipeline of blocks: one block's corners gathered while another's records are made
    // and a third's pushed (the first and last stages in face order, one block at a time).
    struct Block {
      std::uint64_t f0 = 0;
      std::size_t m = 0;
      std::vector<DerefRec<T>> corners = std::vector<DerefRec<T>>(3 * kFaceBlock);
      std::vector<FaceRecords<T>> out = std::vector<FaceRecords<T>>(kFaceBlock);
    };
    std::vector<Block> blocks(kFaceTokens);
    std::uint64_t next_f0 = 0;
    // A block is taken again only after it has left the pipeline: the last stage lets the
    // blocks out in order, so the kFaceTokens - 1 others in flight are the ones after it.
    auto gather = [&](tbb::flow_control& fc) -> Block* {
      if (next_f0 >= faces_) {
        fc.stop();
        return nullptr;
      }
      Block* b = &blocks[next_f0 / kFaceBlock % kFaceTokens];
      b->f0 = next_f0;
      b->m = static_cast<std::size_t>(std::min<std::uint64_t>(kFaceBlock, faces_ - next_f0));
      next_f0 += b->m;
      for (std::size_t k = 0; k < 3 * b->m; ++k)
        if (!source.next(b->corners[k]) || b->corners[k].fc != 3 * b->f0 + k)
          throw InternalError("corner records out of order");
      return b;
    };
    auto make = [&](Block* b) {
      FaceSums& local = sums.local();
      for (std::size_t i = 0; i < b->m; ++i)
        face_records<T>(&b->corners[3 * i], static_cast<std::uint32_t>(b->f0 + i), origin, all_box_, soup != nullptr,
                        b->out[i], local, stars_in_memory_ ? &star_faces_[b->f0 + i] : nullptr);
      return b;
    };
    StarWindow* const window = star_window_obj_.get();
    auto push = [&](Block* b) {
      for (std::size_t i = 0; i < b->m; ++i) {
        const FaceRecords<T>& r = b->out[i];
        if (window)
          window->face(&b->corners[3 * i], r.distinct ? r.star : nullptr);
        else if (r.distinct && !stars_in_memory_)
          for (const StarRec& st : r.star) stars_->push(st);
        if (!r.distinct) dups_->push(r.dup);
        if (soup) soup->push(r.soup);
      }
      ctl_.update(b->f0 + b->m);
      ctl_.check();
    };
    ctl_.begin("faces", faces_, "faces");
    tbb::parallel_pipeline(kFaceTokens, tbb::make_filter<void, Block*>(tbb::filter_mode::serial_in_order, gather) &
                                            tbb::make_filter<Block*, Block*>(tbb::filter_mode::parallel, make) &
                                            tbb::make_filter<Block*, void>(tbb::filter_mode::serial_in_order, push));
    if (renumbered) renumbered->close();
    ctl_.end();
  }

  // Pass 4: around each vertex, its star (one_star, topology.h): the edges to
  // higher-numbered neighbours (each undirected edge is seen once, at its lower end) and the
  // vertex's manifoldness: the stars in memory (stars_in_memory, topology.h), or sorted
  // (sorted_stars), whose face pairs and feature edges are sorted in turn. one_star gets the
  // same records either way, in another order within a star (which changes nothing).
  void star_pass() {
    const double cos_crease = this->cos_crease();
    StarSums total;
    if (stars_in_memory_) {
      // The face pairs straight into the union-finds (their results do not depend on the
      // order of the unions), with no sort. Memory: the stars' at most 0.35 of the share at
      // 36 bytes a face, so the union-finds' 8 bytes a face are at most 0.08 more.
      ctl_.begin("edges", stats_.vertices, "vertices");
      StarCensus census;
      FaceUnions unions(faces_, share(Shares::union_find), tmp_);
      auto unite = [&](const std::vector<PairRec>& pairs) {
        for (const PairRec& p : pairs) unions.add(p);
        ctl_.check();
      };
      stars_in_memory(star_faces_, positions_, stats_.vertices, cos_crease, total, census, unite);
      ctl_.end();
      unions.report(stats_);
      std::vector<StarFace>().swap(star_faces_);
      std::vector<Vec3>().swap(star_pos_);
      read_window_.reset();
      positions_ = nullptr;
      star_totals(total, census);
      return;
    }
    stars_->finish(share(Shares::star_merge));
    pairs_ = sorter<PairRec>(Shares::pair_sort, "pairs");
    StarCensus census, sorted;
    if (const StarWindow* w = star_window_obj_.get()) {
      total.add(w->total());
      census = w->census();
      timing_.stars_in_window = w->settled_records();
    }
    ctl_.begin("edges", stars_->size(), "corners");
    sorted_stars(
        *stars_, vertex_path_, share(Shares::star_range), cos_crease, total, sorted,
        [&](StarSums& part) { take_part(part, Shares::feature_sort); }, progress());
    ctl_.end();
    census.merge(sorted);
    stars_.reset();
    star_window_obj_.reset();
    if (features_) feature_lengths(*features_, total.feature);
    features_.reset();
    star_totals(total, census);
  }

  // A part of the sorted or windowed stars: its face pairs to their sort (the windowed
  // stars': straight into the union-finds, near one another in a file in scan order), and
  // its feature edges whose higher end its positions lacked to theirs (made at the first
  // such edge, in the share f: a mesh in scan order needs none).
  void take_part(StarSums& part, double f, bool unite = false) {
    for (const PairRec& p : part.pairs) {
      if (unite) unions_->add(p);
      else pairs_->push(p);
    }
    if (!part.features.empty() && !features_) features_ = sorter<FeatureEnd>(f, "features");
    for (const FeatureEnd& e : part.features) features_->push(e);
  }
  double cos_crease() const { return std::cos(opt_.crease_angle * M_PI / 180.0); }

  // Whether the stars not in memory take the star window (star_window.h): an indexed mesh
  // at most half of whose vertices are nonlocal.
  bool use_star_window() const {
    if (soup_input_ || opt_.no_star_window || stats_.vertices == 0) return false;
    std::uint64_t n = 0;
    for (std::uint64_t w : nonlocal_) n += static_cast<std::uint64_t>(__builtin_popcountll(w));
    return 2 * n <= stats_.vertices;
  }
  bool by_ranges() const { return !soup_input_ && !corners_; }  // (after the first pass)
  std::size_t range_bytes() const {
    return opt_.vertex_range_bytes ? opt_.vertex_range_bytes : share(Shares::vertex_ranges);
  }
  void mark_nonlocal(std::uint32_t v) { nonlocal_[v >> 6] |= std::uint64_t(1) << (v & 63); }

  // The feature edges' lengths that the stars' positions lacked (feature_lengths, topology.h).
  void feature_lengths(ExternalSorter<FeatureEnd>& features, ExactSum& sum) {
    ctl_.begin("feature edges' lengths", features.size(), "edges");
    features.finish(share(Shares::star_merge));
    detail::feature_lengths(features, vertex_path_, sum, progress());
    ctl_.end();
  }
  void tick(std::uint64_t done) {
    ctl_.update(done);
    ctl_.check();
  }
  std::function<void(std::uint64_t)> progress() {
    return [this](std::uint64_t done) { tick(done); };
  }
  void star_totals(const StarSums& total, const StarCensus& census) {
    // (renumbered, the stars' numbers are not the file's: the ranges' census)
    const StarCensus& c = renumbered_ ? renumbering_.census : census;
    stats_.max_vertex_faces = c.max_faces;
    stats_.busiest_vertex = c.busiest;
    stats_.edges += total.edges;
    stats_.misoriented_edges += total.misoriented;
    stats_.boundary_edges += total.boundary;
    stats_.non_manifold_edges += total.non_manifold_edges;
    stats_.non_manifold_vertices += total.non_manifold_vertices;
    stats_.duplicate_faces += total.duplicates;
    stats_.feature_edge_length = total.feature.value();
  }

  // Pass 5: components and orientability from the face pairs, in face order.
  void union_pass() {
    if (!pairs_) return;  // (done in the star pass)
    pairs_->finish(share(Shares::pair_merge));
    // (the star window's, which has the windowed stars' pairs)
    if (!unions_) unions_ = std::make_unique<FaceUnions>(faces_, share(Shares::union_find), tmp_);
    ctl_.begin("components", pairs_->size(), "edges");
    unite_pairs(*pairs_, *unions_, progress());
    ctl_.end();
    pairs_.reset();
    unions_->report(stats_);
    unions_.reset();
  }

  // The duplicates among faces whose vertices are not distinct (the others' are counted
  // in their stars).
  void duplicate_pass() {
    dups_->finish();
    stats_.duplicate_faces += repeats(*dups_);
    dups_.reset();
  }

  // The sphere's growth pass over the referenced vertices, in vertex order; with the stars
  // in memory, every vertex's coordinates kept (positions_): in the first pass's window when
  // they all fit its ring (read from the file once), else in star_pos_. They are those the
  // corners carry: a vertex converted to T and back is itself (T is float only when every
  // coordinate is a float).
  void sphere_pass() {
    sphere_.start();
    auto grow = [&](std::uint64_t i, const Vec3& p) {
      if (soup_input_ || (referenced_[i >> 6] >> (i & 63) & 1)) sphere_.grow(p);
    };
    if (stars_in_memory_ && read_window_ && read_window_->hold_all(stats_.vertices)) {
      positions_ = read_window_->data();
      for (std::uint64_t i = 0; i < stats_.vertices; ++i) grow(i, positions_[i]);
    } else {
      read_window_.reset();
      if (stars_in_memory_) star_pos_.resize(stats_.vertices);
      RecordReader<Vec3> vr(vertex_path_, std::size_t(1) << 20);
      Vec3 p;
      for (std::uint64_t i = 0; vr.next(p); ++i) {
        grow(i, p);
        if (stars_in_memory_ && i < star_pos_.size()) star_pos_[i] = p;
      }
      if (stars_in_memory_) positions_ = star_pos_.data();
    }
    std::vector<std::uint64_t>().swap(referenced_);
  }

  template <class T>
  std::unique_ptr<TriangleStore> store_pass() {
    ExternalSorter<SoupRec<T>>* soup = this->soup<T>().get();
    soup->finish();
    std::vector<SoupRec<T>> mem;
    if (!opt_.force_store_file && soup->size() * sizeof(SoupRec<T>) <= opt_.store_memory_max && soup->take_in_memory(mem))
      return std::make_unique<MemoryStore<T>>(std::move(mem));
    const std::string path = opt_.store_path.empty() ? tmp_.unique("store") : opt_.store_path;
    ctl_.begin("writing the triangle store", soup->size(), "faces");
    write_store<T>(*soup, path, progress());
    ctl_.end();
    return std::make_unique<FileStore<T>>(path);
  }

  void finalize() {
    stats_.bbox = ref_box_;
    stats_.bbox_diagonal = ref_box_.diagonal();
    stats_.diameter = sphere_.diameter();
    stats_.closed = faces_ > 0 && stats_.boundary_edges == 0;
    stats_.edge_manifold = stats_.non_manifold_edges == 0;
    stats_.vertex_manifold = stats_.non_manifold_vertices == 0;
    stats_.manifold = stats_.edge_manifold && stats_.vertex_manifold;
    if (faces_ > 0 && stats_.closed && stats_.edge_manifold && stats_.misoriented_edges == 0) stats_.volume = volume_;
  }

  // Seconds since the last lap.
  double lap() {
    const double t = clock_.seconds(), d = t - last_lap_;
    last_lap_ = t;
    return d;
  }

  std::string path_;
  IngestOptions opt_;
  Stopwatch clock_;
  double last_lap_ = 0;
  IngestTiming timing_;
  TempDir& tmp_;
  const Control& ctl_;
  double M_;
  MeshStats stats_;
  bool soup_input_ = false;
  bool all_float_ = true;
  Box3 all_box_, ref_box_;
  std::uint64_t faces_ = 0;
  std::string vertex_path_;
  std::vector<std::uint64_t> referenced_;
  std::uint64_t referenced_count_ = 0;
  std::unique_ptr<Spool<FaceRec>> faces_spool_;  // an indexed mesh's faces, in order
  SphereFit sphere_;
  double volume_ = 0;
  std::unique_ptr<ExternalSorter<CornerRec>> corners_;  // (or, once it would spill, none: the ranges)
  std::uint64_t outside_ = 0;                           // corners outside the vertex window
  std::unique_ptr<ExternalSorter<WeldRec>> weld_;
  std::unique_ptr<ExternalSorter<StarRec>> stars_;  // or, when they fit, the stars in memory:
  bool stars_in_memory_ = false;
  std::vector<StarFace> star_faces_;
  std::vector<Vec3> star_pos_;         // the stars' positions_ when the window does not hold them
  std::unique_ptr<VertexWindow> read_window_;  // the first pass's, kept while it may hold them
  const Vec3* positions_ = nullptr;    // with the stars in memory: every vertex's coordinates
  std::unique_ptr<ExternalSorter<DupRec>> dups_;
  std::unique_ptr<ExternalSorter<PairRec>> pairs_;
  std::unique_ptr<FaceUnions> unions_;  // the star window's, then the sorted pairs' too
  std::unique_ptr<ExternalSorter<FeatureEnd>> features_;
  // The star window (star_window.h): its largest lag, the largest lag of a local corner,
  // the nonlocal vertices (a bit each), and the window itself, its figures kept.
  std::uint64_t star_window_ = 0, lag_max_ = 0;
  std::vector<std::uint64_t> nonlocal_;
  FirstReferences firsts_;  // and whether the ranges number the vertices by them (vertex_ranges.h)
  bool renumbered_ = false;
  Renumbering renumbering_;
  std::unique_ptr<StarWindow> star_window_obj_;
  // The store's sort, of the coordinates' type (float when every one is a float).
  std::unique_ptr<ExternalSorter<SoupRec<float>>> soup_float_;
  std::unique_ptr<ExternalSorter<SoupRec<double>>> soup_double_;
  std::unique_ptr<VertexRanges<float>> ranges_float_;  // and the dereference by vertex ranges
  std::unique_ptr<VertexRanges<double>> ranges_double_;
  template <class T, class F, class D>
  static auto& of_type(F& f, D& d) {
    if constexpr (std::is_same_v<T, float>) return f;
    else return d;
  }
  template <class T>
  auto& soup() { return of_type<T>(soup_float_, soup_double_); }
  template <class T>
  auto& ranges() { return of_type<T>(ranges_float_, ranges_double_); }
};

}  // namespace

bool ingest_sorts_stars(std::uint64_t faces, std::uint64_t vertices, std::size_t memory_bytes) {
  const double share = static_cast<double>(memory_bytes) * Shares::star_sort;
  return stars_in_memory_bytes(faces, vertices) > static_cast<std::size_t>(share);
}

IngestResult ingest_mesh(const std::string& path, const IngestOptions& options, TempDir& scratch,
                         const Control& control) {
  return Ingest(path, options, scratch, control).run();
}

void stream_faces(const std::string& path, std::size_t memory_bytes, TempDir& scratch, const Control& control,
                  const FaceVisitor& visit) {
  IngestOptions o;
  o.memory_bytes = memory_bytes;
  Ingest(path, o, scratch, control).stream(visit);
}

}  // namespace metro
