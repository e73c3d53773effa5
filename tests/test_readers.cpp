#include <gtest/gtest.h>

#include "helpers.h"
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
  // bun000: CRLF header, a range_grid element instead of faces.
  IndexedMesh raw = read_mesh(datasets() + "/stanford_bunny/data/bun000.ply");
  EXPECT_EQ(raw.vertices.size(), 40256u);
  EXPECT_EQ(raw.faces.size(), 0u);
  // lato000: a camera element first, extra vertex and face properties.
  EXPECT_EQ(read_mesh(datasets() + "/meshlab_samples/rangemaps/lato000.ply").faces.size(), 86766u);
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
