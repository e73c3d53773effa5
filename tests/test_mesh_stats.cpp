// ingest/mesh_stats.cpp: the MESH object, its lossless cache form and Figure 4's table.

#include <gtest/gtest.h>

#include "helpers.h"
#include "metro/ingest/ingest.h"
#include "metro/ingest/mesh_stats.h"

using namespace metro;
using namespace metro::test;

namespace {

MeshStats stats_of(const PolyMesh& m, const std::string& name) {
  Scratch s;
  return ingest_mesh(s.write(name, ply_ascii(m)), IngestOptions(), s.dir()).stats;
}

TEST(MeshStats, SerializeIsLossless) {
  MeshStats a = stats_of(icosphere(2, 0.9), "sphere.ply");
  a.volume = 1.0 / 3.0;  // a value with no short decimal form
  a.area = std::nextafter(a.area, 10.0);
  const MeshStats b = MeshStats::deserialize(a.serialize());
  EXPECT_EQ(a.to_json(), b.to_json());
  EXPECT_EQ(a.serialize(), b.serialize());
  EXPECT_EQ(b.area, a.area);
  EXPECT_EQ(*b.volume, *a.volume);
  EXPECT_THROW(MeshStats::deserialize("vertices x\n"), IoError);
}

TEST(MeshStats, JsonHasEveryKeyOfTheMeshObject) {
  const std::string j = stats_of(cube(), "cube.ply").to_json();
  for (const char* key : {"\"file\"", "\"format\"", "\"vertices\"", "\"faces\"", "\"area\"", "\"volume\"", "\"bbox_min\"", "\"bbox_max\"",
                          "\"bbox_diagonal\"", "\"components\"", "\"orientable\"", "\"manifold\"", "\"closed\""})
    EXPECT_NE(j.find(key), std::string::npos) << key << " in " << j;
}

TEST(MeshStats, OpenGridHasNoVolumeAndItsBoundary) {
  const MeshStats s = stats_of(triangulated(grid(4, 3)), "grid.ply");
  EXPECT_EQ(s.vertices, 20u);
  EXPECT_EQ(s.faces, 24u);
  EXPECT_FALSE(s.closed);
  EXPECT_FALSE(s.volume.has_value());
  EXPECT_EQ(s.boundary_edges, 2u * (4 + 3));
  EXPECT_EQ(s.edges, 4u * 4 + 5u * 3 + 12u);  // rows, columns, diagonals
  EXPECT_NEAR(s.area, 1.0, 1e-12);
  EXPECT_EQ(s.components, 1u);
  EXPECT_NE(s.to_json().find("\"volume\": null"), std::string::npos) << s.to_json();
}

TEST(MeshStats, TableShowsBothMeshesSideBySide) {
  const MeshStats a = stats_of(cube(), "cube.ply"), b = stats_of(cube(2), "big.ply");
  const std::string one = stats_table(&a, nullptr), two = stats_table(&a, &b);
  EXPECT_NE(one.find("cube.ply"), std::string::npos) << one;
  EXPECT_NE(two.find("big.ply"), std::string::npos) << two;
  EXPECT_NE(two.find("24"), std::string::npos);  // the big cube's area
  EXPECT_GT(two.size(), one.size());
}

}  // namespace
