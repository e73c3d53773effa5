#include <gtest/gtest.h>

#include "helpers.h"
#include "metro/core/temp_dir.h"
#include "metro/io/alignment.h"
#include "metro/core/error.h"
#include "metro/ingest/ingest.h"
#include "metro/io/mesh_reader.h"
#include "metro/io/read_ahead.h"

using namespace metro;
using namespace metro::test;

namespace {

double area_of(const IndexedMesh& m) {
  double a = 0;
  for (const Face& f : m.faces)
    a += 0.5 * norm(cross(m.vertices[f[1]] - m.vertices[f[0]], m.vertices[f[2]] - m.vertices[f[0]]));
  return a;
}

struct Encoding {
  const char* name;
  std::string data;
  MeshFormat format;
};

TEST(Readers, OneMeshInThirteenEncodingsGivesTheSameTriangles) {
  const PolyMesh quads = grid(12, 9, 0.0, true);
  const PolyMesh tris = triangulated(quads);
  const double ref_area = tris.area();
  const std::size_t ref_faces = tris.faces.size();
  std::vector<Encoding> encodings = {
      {"crlf.ply", ply_ascii(tris, "\r\n"), MeshFormat::ply_ascii},
      {"be_double.ply", ply_big_endian_double(tris), MeshFormat::ply_binary_big_endian},
      {"le_camera_zyx.ply", ply_little_endian_camera_zyx(tris), MeshFormat::ply_binary_little_endian},
      {"quads.ply", ply_ascii(quads), MeshFormat::ply_ascii},
      {"quads_le.ply", ply_little_endian_camera_zyx(quads), MeshFormat::ply_binary_little_endian},
      {"quads.off", off(quads), MeshFormat::off},
      {"quads.obj", obj(quads), MeshFormat::obj},
      {"ascii.stl", stl_ascii(tris), MeshFormat::stl_ascii},
      {"binary.stl", stl_binary(tris), MeshFormat::stl_binary},
      {"quads.iv", inventor(quads), MeshFormat::inventor},
      {"mesh.raw", raw_text(tris), MeshFormat::raw_text},
      {"float.rawb", raw_binary(tris, false), MeshFormat::raw_binary},
      {"double.rawb", raw_binary(tris, true), MeshFormat::raw_binary},
  };
  Scratch s;
  for (const auto& e : encodings) {
    SCOPED_TRACE(e.name);
    std::string path = s.write(e.name, e.data);
    EXPECT_EQ(detect_format(path), e.format);
    IndexedMesh m = read_mesh(path);
    EXPECT_EQ(m.faces.size(), ref_faces);
    EXPECT_EQ(m.vertices.size(), tris.vertices.size());
    EXPECT_NEAR(area_of(m), ref_area, 1e-9 * ref_area);
    // The whole pipeline agrees too.
    IngestOptions o;
    IngestResult r = ingest_mesh(path, o, s.dir());
    EXPECT_EQ(r.stats.faces, ref_faces);
    EXPECT_NEAR(r.stats.area, ref_area, 1e-9 * ref_area);
    EXPECT_EQ(r.stats.boundary_edges, 2u * (12 + 9));
    EXPECT_EQ(r.stats.components, 1u);
  }
}

TEST(Readers, ContentWinsOverTheExtension) {
  Scratch s;
  const PolyMesh m = triangulated(grid(2, 2));
  std::string p = s.write("actually_ply.obj", ply_ascii(m));
  EXPECT_EQ(detect_format(p), MeshFormat::ply_ascii);
  EXPECT_EQ(read_mesh(p).faces.size(), 8u);
  p = s.write("actually_off.stl", off(m));
  EXPECT_EQ(detect_format(p), MeshFormat::off);
}

TEST(Readers, ChunkSizeDoesNotChangeWhatIsRead) {
  Scratch s;
  const PolyMesh quads = grid(7, 5, 0.0, true);
  for (std::string name : {"a.ply", "a.off", "a.obj", "a.iv", "a.stl"}) {
    std::string data = name == "a.ply" ? ply_little_endian_camera_zyx(quads)
                       : name == "a.off" ? off(quads)
                       : name == "a.obj" ? obj(quads)
                       : name == "a.iv"  ? inventor(quads)
                                         : stl_binary(quads);
    std::string path = s.write(name, data);
    auto collect = [&](std::size_t max) {
      auto r = open_mesh(path);
      MeshChunk c;
      std::vector<Vec3> v;
      std::vector<Face> f;
      std::vector<Triangle> t;
      std::size_t chunks = 0;
      while (r->next(c, max)) {
        ++chunks;
        EXPECT_LE(c.items(), max + 8);  // a polygon is never split
        v.insert(v.end(), c.vertices.begin(), c.vertices.end());
        f.insert(f.end(), c.faces.begin(), c.faces.end());
        t.insert(t.end(), c.soup.begin(), c.soup.end());
      }
      return std::make_tuple(v, f, t.size(), chunks);
    };
    auto [v1, f1, t1, c1] = collect(3);
    auto [v2, f2, t2, c2] = collect(1 << 20);
    EXPECT_EQ(v1, v2) << name;
    EXPECT_EQ(f1, f2) << name;
    EXPECT_EQ(t1, t2) << name;
    EXPECT_GT(c1, c2) << name;
  }
}

TEST(Readers, FloatPropertiesAreRoundedToFloat) {
  // An ascii PLY that declares float gives the same coordinates as a binary one would.
  Scratch s;
  std::string p = s.write("f.ply",
                          "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                          "element face 1\nproperty list uchar int vertex_indices\nend_header\n0.1 0 0\n1 0.2 0\n0 1 0.3\n3 0 1 2\n");
  IndexedMesh m = read_mesh(p);
  EXPECT_EQ(m.vertices[0].x, double(0.1f));
  EXPECT_EQ(m.vertices[2].z, double(0.3f));
  EXPECT_TRUE(open_mesh(p)->declared_float());
}

TEST(Readers, TriangleStripsArePlyFacesToo) {
  Scratch s;
  std::string p = s.write("strip.ply",
                          "ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\nproperty float y\nproperty float z\n"
                          "element tristrips 1\nproperty list int int vertex_indices\nend_header\n"
                          "0 0 0\n1 0 0\n0 1 0\n1 1 0\n2 1 0\n6 0 1 2 3 -1 4\n");
  IndexedMesh m = read_mesh(p);
  ASSERT_EQ(m.faces.size(), 2u);
  EXPECT_EQ(m.faces[0], (Face{0, 1, 2}));
  EXPECT_EQ(m.faces[1], (Face{2, 1, 3}));  // odd triangles keep the winding
}

TEST(Readers, RealScansWithTheirQuirks) {
  if (!have_datasets()) GTEST_SKIP() << "../shared/datasets not present";
  // lucy_15k: the first byte of the binary body is 0x0a.
  EXPECT_EQ(read_mesh(datasets() + "/other_scans/lucy_15k.ply").faces.size(), 15000u);
  // screwdriver: big-endian, "element vertex       6789".
  IndexedMesh sd = read_mesh(datasets() + "/meshlab_samples/screwdriver.ply");
  EXPECT_EQ(sd.vertices.size(), 6789u);
  EXPECT_EQ(sd.faces.size(), 13574u);
  // bun000: CRLF header, a range_grid element instead of faces: read as its triangles.
  IndexedMesh raw = read_mesh(datasets() + "/stanford_bunny/data/bun000.ply");
  EXPECT_EQ(raw.vertices.size(), 40256u);
  EXPECT_EQ(raw.faces.size(), 78336u);  // (--grid-max-edge 4 drops 976 of 79312)
  // lato000: a camera element first, extra vertex and face properties.
  EXPECT_EQ(read_mesh(datasets() + "/meshlab_samples/rangemaps/lato000.ply").faces.size(), 86766u);
}

// A range image (PLY range_grid, docs/formats.md): a 4 x 3 grid of points at z = 0 but
// one far behind (a depth jump), cells of four, three and fewer valid points.
std::string range_grid_ply(bool binary) {
  // Row-major cells (4 columns, 3 rows); -1: no point.
  const int cells[12] = {0, 1, 2, -1,  //
                         3, 4, 5, 6,   //
                         7, -1, 8, 9};
  const double pts[10][3] = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0},     {0, 1, 0},   {1, 1, 0},
                             {2, 1.1, 0}, {3, 1, 0}, {0, 2, 0}, {2, 2, -50}, {3, 2, 0}};
  std::string h = std::string("ply\nformat ") + (binary ? "binary_little_endian" : "ascii") +
                  " 1.0\nobj_info is_cyberware_data 1\nobj_info num_cols 4\nobj_info num_rows 3\n"
                  "element vertex 10\nproperty float x\nproperty float y\nproperty float z\n"
                  "element range_grid 12\nproperty list uchar int vertex_indices\nend_header\n";
  for (const auto& p : pts) {
    if (binary) {
      for (double c : p) {
        const float f = static_cast<float>(c);
        h.append(reinterpret_cast<const char*>(&f), 4);
      }
    } else {
      h += std::to_string(p[0]) + " " + std::to_string(p[1]) + " " + std::to_string(p[2]) + "\n";
    }
  }
  for (int c : cells) {
    if (binary) {
      const unsigned char n = c >= 0;
      h.append(reinterpret_cast<const char*>(&n), 1);
      if (c >= 0) h.append(reinterpret_cast<const char*>(&c), 4);
    } else {
      h += c >= 0 ? "1 " + std::to_string(c) + "\n" : "0\n";
    }
  }
  return h;
}

// Its cells' triangles: four valid points give two split along the shorter diagonal, three
// give one, wound as Stanford's triangulations of its range images; with the default
// --grid-max-edge the triangles that reach the far point are dropped, with 0 none is.
TEST(Readers, RangeGridsAreTheirCellsTriangles) {
  Scratch s;
  for (bool binary : {false, true}) {
    const std::string path = s.write(binary ? "g.ply" : "ga.ply", range_grid_ply(binary));
    ReadOptions all;
    all.grid_max_edge = 0;
    set_read_options(all);
    IndexedMesh m = read_mesh(path);
    EXPECT_EQ(m.vertices.size(), 10u);
    // Cell (0,0): 0 1 3 4, diagonals 0-4 and 1-3 equal: 0-4 (a-e) taken. Cell (0,1): 1 2 4 5,
    // 1-5 (sqrt 2.21) longer than 2-4 (sqrt 2): split 2-4. Cell (0,2): 2 - 5 6: three valid.
    // Cell (1,0): 3 4 7 -: three. Cell (1,1): 4 5 - 8: three. Cell (1,2): 5 6 8 9: the
    // shorter diagonal is 6-8? |5-9| = sqrt(1 + 0.81), |6-8| = sqrt(1 + 1 + 2500): 5-9.
    const std::vector<Face> expect = {{0, 4, 3}, {0, 1, 4}, {1, 2, 4}, {2, 5, 4}, {2, 6, 5}, {3, 4, 7},
                                      {4, 5, 8}, {5, 9, 8}, {5, 6, 9}};
    EXPECT_EQ(m.faces, expect) << (binary ? "binary" : "ascii");
    EXPECT_EQ(open_mesh(path)->declared_faces(), 12u);  // at most two a cell
    set_read_options(ReadOptions());  // the default, 4 x the median grid edge (1)
    m = read_mesh(path);
    const std::vector<Face> near = {{0, 4, 3}, {0, 1, 4}, {1, 2, 4}, {2, 5, 4}, {2, 6, 5}, {3, 4, 7}, {5, 6, 9}};
    EXPECT_EQ(m.faces, near) << (binary ? "binary" : "ascii");
    // Any chunk size: the same triangles.
    auto r = open_mesh(path);
    MeshChunk c;
    std::vector<Face> f;
    while (r->next(c, 2)) f.insert(f.end(), c.faces.begin(), c.faces.end());
    EXPECT_EQ(f, near);
  }
}

// A bad range image names the file and the line: a cell of two points, an index out of
// range, no grid size, a cell count that is not the grid's, a grid before the vertices.
TEST(Readers, BadRangeGridsNameTheLine) {
  Scratch s;
  const std::string good = range_grid_ply(false);
  auto replaced = [&](const std::string& from, const std::string& to) {
    std::string t = good;
    const std::size_t at = t.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return t.replace(at, from.size(), to);
  };
  const std::pair<std::string, std::string> cases[] = {
      {replaced("1 7\n", "2 7 8\n"), "line 31: range_grid cell 8 has 2 points (a cell holds 0 or 1)"},
      {replaced("1 9\n", "1 10\n"), "line 34: range_grid cell 11: vertex index 10 out of range (10 vertices)"},
      {replaced("obj_info num_rows 3\n", ""), "needs the grid's size"},
      {replaced("obj_info num_rows 3\n", "obj_info num_rows 2\n"), "12 cells, not num_cols x num_rows = 4 x 2"},
      {replaced("element vertex 10\nproperty float x\nproperty float y\nproperty float z\n"
                "element range_grid 12\nproperty list uchar int vertex_indices\n",
                "element range_grid 12\nproperty list uchar int vertex_indices\n"
                "element vertex 10\nproperty float x\nproperty float y\nproperty float z\n"),
       "comes before the vertex element"}};
  for (const auto& [text, message] : cases) {
    const std::string path = s.write("bad.ply", text);
    try {
      read_mesh(path);
      ADD_FAILURE() << "no error for: " << message;
    } catch (const ParseError& e) {
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(message), std::string::npos) << message << " in: " << e.what();
    }
  }
}

// The raw bunny images, read with --grid-max-edge 0, are the triangles of their registered
// copies (triangulated by the same rule: same vertex order, same windings).
TEST(Readers, TheBunnysRangeImagesAreStanfordsTriangulations) {
  if (!have_datasets()) GTEST_SKIP() << "../shared/datasets not present";
  ReadOptions all;
  all.grid_max_edge = 0;
  set_read_options(all);
  for (const char* name : {"bun000", "bun090", "chin", "top3"}) {
    const IndexedMesh raw = read_mesh(datasets() + "/stanford_bunny/data/" + name + ".ply");
    const IndexedMesh tri = read_mesh(datasets() + "/stanford_bunny/scans_triangulated_aligned/" + name + ".ply");
    auto canon = [](std::vector<Face> fs) {  // each face from its lowest corner, then sorted
      for (Face& f : fs) {
        while (f[0] > f[1] || f[0] > f[2]) f = {f[1], f[2], f[0]};
      }
      std::sort(fs.begin(), fs.end());
      return fs;
    };
    EXPECT_EQ(raw.vertices.size(), tri.vertices.size()) << name;
    EXPECT_EQ(canon(raw.faces), canon(tri.faces)) << name;
  }
  set_read_options(ReadOptions());
}

// A mesh read through a matrix: every vertex p' = M [p; 1] in double (so a float file's
// coordinates are no longer declared float), the faces as they are, and reversed by a
// mirror (negative determinant), so that the outside stays the outside.
TEST(Readers, TransformsAreAppliedInDoubleAndMirrorsReverseTheFaces) {
  Scratch s;
  const std::string path = s.write("c.ply", ply_float(triangulated(cube())));
  const IndexedMesh plain = read_mesh(path);
  const Transform t = Transform::parse("0 -2 0 0.1, 2 0 0 -0.3, 0 0 2 1e-3, 0 0 0 1", "test");
  EXPECT_GT(t.determinant(), 0);
  ReadOptions o;
  o.transforms.push_back({absolute_path(path), t});
  set_read_options(o);
  IndexedMesh moved = read_mesh(path);
  ASSERT_EQ(moved.vertices.size(), plain.vertices.size());
  for (std::size_t i = 0; i < plain.vertices.size(); ++i) {
    const Vec3& p = plain.vertices[i];
    EXPECT_EQ(moved.vertices[i], (Vec3{-2 * p.y + 0.1, 2 * p.x - 0.3, 2 * p.z + 1e-3})) << i;
  }
  EXPECT_EQ(moved.faces, plain.faces);
  EXPECT_FALSE(open_mesh(path)->declared_float());
  o.transforms[0].second = Transform::parse("-1 0 0 0  0 1 0 0  0 0 1 0  0 0 0 1", "test");
  set_read_options(o);
  IndexedMesh mirrored = read_mesh(path);
  for (std::size_t f = 0; f < plain.faces.size(); ++f)
    EXPECT_EQ(mirrored.faces[f], (Face{plain.faces[f][0], plain.faces[f][2], plain.faces[f][1]})) << f;
  set_read_options(ReadOptions());
  // 15 numbers, 17, a word, a projective last row, a singular matrix, an infinity.
  for (const char* bad : {"1 0 0 0 0 1 0 0 0 0 1 0 0 0 0", "1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1 0",
                          "1 0 0 x 0 1 0 0 0 0 1 0 0 0 0 1", "1 0 0 0 0 1 0 0 0 0 1 0 0 0 1 1",
                          "1 0 0 0 0 1 0 0 0 0 0 0 0 0 0 1", "1 0 0 inf 0 1 0 0 0 0 1 0 0 0 0 1"})
    EXPECT_THROW(Transform::parse(bad, "--transform-a"), UsageError) << bad;
}

// The registration files: a Stanford .conf (p' = R(q)^T p + t, which takes the raw bunny
// images onto their registered copies) and a MeshLab .mlp (its MLMatrix44 as it is).
TEST(Readers, RegistrationFilesPlaceEachScanByItsName) {
  if (!have_datasets()) GTEST_SKIP() << "../shared/datasets not present";
  const std::string bunny = datasets() + "/stanford_bunny/";
  const std::vector<Placement> conf = read_alignment(bunny + "data/bun.conf");
  EXPECT_EQ(conf.size(), 10u);
  for (const char* name : {"bun045", "top2", "ear_back"}) {
    const Placement* p = placement_of(conf, std::string("/any/dir/") + name + ".ply");
    ASSERT_NE(p, nullptr) << name;
    ReadOptions none;
    none.grid_max_edge = 0;
    set_read_options(none);
    const IndexedMesh raw = read_mesh(bunny + "data/" + name + ".ply");
    const IndexedMesh reg = read_mesh(bunny + "scans_triangulated_aligned/" + name + ".ply");
    double worst = 0;
    for (std::size_t i = 0; i < raw.vertices.size(); i += 97)
      worst = std::max(worst, norm(p->transform.apply(raw.vertices[i]) - reg.vertices[i]));
    EXPECT_LT(worst, 1e-6) << name;  // (the registered copy is in float)
  }
  set_read_options(ReadOptions());
  EXPECT_EQ(placement_of(conf, "bun_zipper.ply"), nullptr);
  const std::vector<Placement> mlp = read_alignment(datasets() + "/meshlab_samples/rangemaps/partial.mlp");
  const Placement* lato = placement_of(mlp, "lato000.ply");
  ASSERT_NE(lato, nullptr);
  EXPECT_EQ(lato->transform.m[0], 0.757015);
  EXPECT_EQ(lato->transform.m[7], 775.352);
  EXPECT_EQ(lato->transform.m[11], -822.734);
  // Malformed ones name the file and the line.
  Scratch s;
  const std::string bad = s.write("bad.conf", "camera 0 0 0 0 0 0 1\nbmesh a.ply 0 0 0 0 0 1\n");
  try {
    read_alignment(bad);
    ADD_FAILURE() << "no error";
  } catch (const UsageError& e) {
    EXPECT_NE(std::string(e.what()).find("bad.conf: line 2:"), std::string::npos) << e.what();
  }
  EXPECT_THROW(read_alignment(s.write("empty.conf", "camera 0 0 0 0 0 0 1\n")), UsageError);
  EXPECT_THROW(read_alignment(s.path("missing.conf")), UsageError);
}

// Library-level checks of the bad-input fixtures: the error names the file and where.
struct Bad {
  const char* file;
  ParseError::Where where;
  std::uint64_t position;  // 0: do not check
  const char* message;
};

TEST(Readers, BadInputNamesFileAndPosition) {
  const Bad cases[] = {
      {"empty.ply", ParseError::Where::none, 0, "empty file"},
      {"garbage.bin", ParseError::Where::none, 0, "unrecognised format"},
      {"words.txt", ParseError::Where::none, 0, "unrecognised format"},
      {"no_end_header.ply", ParseError::Where::line, 9, "end_header"},
      {"unknown_format.ply", ParseError::Where::line, 2, "unknown PLY format"},
      {"truncated_ascii.ply", ParseError::Where::line, 15, "truncated"},
      {"truncated_binary.ply", ParseError::Where::byte, 0, "truncated"},
      {"index_out_of_range.ply", ParseError::Where::line, 14, "out of range"},
      {"bad_index_binary.ply", ParseError::Where::byte, 0, "out of range"},
      {"negative_index.ply", ParseError::Where::line, 13, "negative"},
      {"huge_count.ply", ParseError::Where::byte, 0, "declares elements needing"},
      {"nan_coordinate.ply", ParseError::Where::line, 11, "non-finite"},
      {"nan_binary.ply", ParseError::Where::byte, 0, "non-finite"},
      {"text_for_number.ply", ParseError::Where::line, 11, "expected a number"},
      {"two_vertex_face.ply", ParseError::Where::line, 13, "at least 3"},
      {"trailing_data.ply", ParseError::Where::line, 14, "after the last element"},
      {"no_z.ply", ParseError::Where::line, 3, "x, y or z"},
      {"index_out_of_range.off", ParseError::Where::line, 8, "out of range"},
      {"inf_coordinate.off", ParseError::Where::line, 5, "non-finite"},
      {"truncated.off", ParseError::Where::line, 2, "more bytes than the file holds"},
      {"index_zero.obj", ParseError::Where::line, 5, "out of range"},
      {"negative_out_of_range.obj", ParseError::Where::line, 4, "out of range"},
      {"unknown_statement.obj", ParseError::Where::line, 3, "unknown OBJ statement"},
      {"bad_vertex.stl", ParseError::Where::line, 0, "expected a number"},
      {"truncated_ascii.stl", ParseError::Where::line, 0, "truncated"},
      {"truncated_binary.stl", ParseError::Where::byte, 184, "truncated"},
      {"index_out_of_range.iv", ParseError::Where::line, 4, "out of range"},
      {"unclosed.iv", ParseError::Where::line, 0, "unclosed"},
      {"index_out_of_range.raw", ParseError::Where::line, 5, "out of range"},
      {"truncated.raw", ParseError::Where::byte, 68, "truncated"},
      // (found by fuzz_ply: counts whose byte total exceeded 2^64 were cast to an integer)
      {"fuzz_raw_absurd_counts.raw", ParseError::Where::byte, 96, "bytes) but the file has 96"},
      {"far_coordinate.ply", ParseError::Where::line, 12, "beyond +-1e30 (metro's range)"},
      {"far_coordinate.off", ParseError::Where::line, 4, "beyond +-1e30"},
      {"does_not_exist.ply", ParseError::Where::none, 0, "cannot open"},
  };
  for (const Bad& c : cases) {
    SCOPED_TRACE(c.file);
    std::string path = fixture(std::string("bad/") + c.file);
    try {
      read_mesh(path);
      ADD_FAILURE() << "no error";
    } catch (const ParseError& e) {
      EXPECT_EQ(e.path(), path);
      EXPECT_EQ(e.where(), c.where);
      if (c.position) {
        EXPECT_EQ(e.position(), c.position);
      }
      EXPECT_NE(e.detail().find(c.message), std::string::npos) << e.what();
    }
  }
}

}  // namespace

namespace {

// Work is bounded by the file's bytes, never by a declared count: an element without
// properties holds no data whatever its count (it used to loop 2^63 times); a count whose
// bytes overflow 64 bits is refused with its real size.
TEST(Readers, DeclaredCountsDoNotMakeWork) {
  using namespace metro::test;
  Scratch s;
  const std::string body = "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                           "element face 1\nproperty list uchar int vertex_indices\nend_header\n";
  const std::string junk = s.write("junk.ply", "ply\nformat ascii 1.0\nelement junk 9223372036854775807\n" + body +
                                                   "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  RunResult r = run_metro("stats " + junk + " --json -");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("\"faces\": 1"), std::string::npos) << r.out;
  std::string bin = "ply\nformat binary_little_endian 1.0\nelement junk 18446744073709551615\n" + body;
  const float v[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  bin.append(reinterpret_cast<const char*>(v), sizeof v);
  const unsigned char n = 3;
  const std::int32_t idx[3] = {0, 1, 2};
  bin.append(reinterpret_cast<const char*>(&n), 1).append(reinterpret_cast<const char*>(idx), sizeof idx);
  r = run_metro("stats " + s.write("junk_bin.ply", bin) + " --json -");
  ASSERT_EQ(r.code, 0) << r.err;
  // A skipped element of 2^64 - 1 records of 4 bytes: refused, its size told as it is.
  const std::string huge = s.write("huge.ply", "ply\nformat binary_little_endian 1.0\nelement extra 18446744073709551615\n"
                                                "property int k\n" + body);
  r = run_metro("stats " + huge);
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_EQ(r.err.find("at least 0 bytes"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("7.379e+19"), std::string::npos) << r.err;
}


}  // namespace

namespace {

// Ascii STL keywords in any case (SOLID, FACET, ...): such a file was read as binary.
TEST(Readers, AsciiStlKeywordsInAnyCase) {
  using namespace metro::test;
  Scratch s;
  std::string text = stl_ascii(cube());
  for (char& c : text) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  RunResult up = run_metro("stats " + s.write("upper.stl", text) + " --json -");
  RunResult low = run_metro("stats " + s.write("lower.stl", stl_ascii(cube())) + " --json -");
  ASSERT_EQ(up.code, 0) << up.err;
  ASSERT_EQ(low.code, 0) << low.err;
  EXPECT_NE(up.out.find("\"STL ascii\""), std::string::npos) << up.out;
  auto from_faces = [](const std::string& j) { return j.substr(j.find("\"vertices\"")); };
  EXPECT_EQ(from_faces(up.out), from_faces(low.out));
}

// What editors and writers leave in text files: a UTF-8 byte order mark before any text
// format, blanks after "ply", a long comment in a PLY header. Each reads as the plain file
// does; a long header line that is not a comment is still refused, naming its line.
TEST(Readers, ByteOrderMarksTrailingBlanksAndLongComments) {
  using namespace metro::test;
  Scratch s;
  const std::string bom = "\xEF\xBB\xBF";
  const struct {
    const char* name;
    std::string text;
  } plain[] = {{"c.ply", ply_ascii(cube())}, {"c.off", off(cube())}, {"c.obj", obj(cube())}, {"c.stl", stl_ascii(cube())}};
  for (const auto& p : plain) {
    SCOPED_TRACE(p.name);
    const IndexedMesh a = read_mesh(s.write(std::string("plain_") + p.name, p.text));
    const IndexedMesh b = read_mesh(s.write(std::string("bom_") + p.name, bom + p.text));
    EXPECT_EQ(a.vertices.size(), b.vertices.size());
    EXPECT_EQ(a.faces.size(), b.faces.size());
    EXPECT_GT(a.faces.size(), 0u);
  }
  std::string ply = ply_ascii(cube());
  const IndexedMesh ref = read_mesh(s.write("ref.ply", ply));
  EXPECT_EQ(read_mesh(s.write("blank.ply", "ply \t" + ply.substr(3))).faces.size(), ref.faces.size());
  const std::string comment = "comment " + std::string(100000, 'x') + "\n";
  const std::size_t second = ply.find('\n') + 1;
  EXPECT_EQ(read_mesh(s.write("comment.ply", ply.substr(0, second) + comment + ply.substr(second))).faces.size(),
            ref.faces.size());
  const std::string junk = "element " + std::string(70000, 'y') + " 1\n";
  try {
    read_mesh(s.write("long.ply", ply.substr(0, second) + junk + ply.substr(second)));
    ADD_FAILURE() << "no error";
  } catch (const ParseError& e) {
    EXPECT_EQ(e.where(), ParseError::Where::line);
    EXPECT_EQ(e.position(), 2u);
    EXPECT_NE(std::string(e.what()).find("longer than 65536"), std::string::npos) << e.what();
  }
}

}  // namespace

namespace {

// What a reader gives, chunk by chunk, through ReadAhead (ahead or in line) with chunks
// of at most `max` items: every chunk's contents and bytes_read(), then the error, if
// any (its message, and how many chunks came before it).
struct Chunks {
  std::vector<std::vector<Vec3>> vertices;
  std::vector<std::vector<Face>> faces;
  std::vector<std::size_t> soup;
  std::vector<std::uint64_t> bytes;
  std::string error;
  bool operator==(const Chunks& o) const {
    return vertices == o.vertices && faces == o.faces && soup == o.soup && bytes == o.bytes && error == o.error;
  }
};
Chunks chunks_of(const std::string& path, std::size_t max, bool ahead) {
  Chunks out;
  try {
    auto r = open_mesh(path);
    ReadAhead chunks(*r, max, ahead);
    MeshChunk c;
    while (chunks.next(c)) {
      out.vertices.push_back(c.vertices);
      out.faces.push_back(c.faces);
      out.soup.push_back(c.soup.size());
      out.bytes.push_back(chunks.bytes_read());
    }
    EXPECT_FALSE(chunks.next(c));  // and stays at the end
    EXPECT_EQ(c.items(), 0u);
  } catch (const Error& e) {
    out.error = e.what();
  }
  return out;
}

// The chunks decoded ahead, on another thread, are the reader's chunks in its order, and a
// bad file's error comes after the same chunks, with the same message.
TEST(Readers, ReadingAheadGivesTheReadersChunksAndErrors) {
  Scratch s;
  const PolyMesh quads = grid(40, 30, 0.0, true);
  std::vector<std::string> paths = {s.write("a.ply", ply_little_endian_camera_zyx(quads)), s.write("a.off", off(quads)),
                                    s.write("a.obj", obj(quads)), s.write("a.stl", stl_binary(quads))};
  for (const char* bad : {"truncated_ascii.ply", "truncated_binary.ply", "index_out_of_range.ply",
                          "bad_index_binary.ply", "nan_binary.ply", "trailing_data.ply", "truncated.off",
                          "truncated_binary.stl", "index_out_of_range.iv", "truncated.raw", "empty.ply"})
    paths.push_back(fixture(std::string("bad/") + bad));
  std::size_t errors = 0;
  for (const std::string& path : paths) {
    SCOPED_TRACE(path);
    for (std::size_t max : {std::size_t(1), std::size_t(7), std::size_t(1) << 16}) {
      const Chunks in_line = chunks_of(path, max, false);
      EXPECT_EQ(chunks_of(path, max, true), in_line) << max;
      if (max == 7) {
        errors += !in_line.error.empty();
        if (in_line.error.empty()) {
          EXPECT_GT(in_line.vertices.size(), 10u);  // many chunks, so that reading ahead was exercised
        }
      }
    }
  }
  EXPECT_EQ(errors, paths.size() - 4);
}

// A caller that stops early (an error of its own) leaves a decode running: ReadAhead
// waits for it, and nothing else happens.
TEST(Readers, ReadingAheadCanBeAbandoned) {
  Scratch s;
  const std::string path = s.write("a.ply", ply_little_endian_camera_zyx(grid(40, 30, 0.0, true)));
  auto r = open_mesh(path);
  {
    ReadAhead chunks(*r, 5, true);
    MeshChunk c;
    ASSERT_TRUE(chunks.next(c));
    ASSERT_TRUE(chunks.next(c));
  }
  MeshChunk c;
  std::size_t more = 0;
  while (r->next(c, 5)) ++more;  // the reader itself goes on where the decode left it
  EXPECT_GT(more, 10u);
}

}  // namespace
