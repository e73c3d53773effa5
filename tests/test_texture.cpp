// answers/texture.cpp: error textures (OBJ + MTL + PNG, or PLY with TextureFile), from a
// generated pair whose every error is known.

#include <gtest/gtest.h>

#include <random>
#include <sstream>

#include "helpers.h"

using namespace metro;
using namespace metro::test;

namespace {

std::vector<std::string> lines_starting(const std::string& text, const std::string& prefix) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);)
    if (line.rfind(prefix, 0) == 0) out.push_back(line);
  return out;
}


// A cube inside one 1.1 times larger: every sample's signed error is +0.05 (the outer
// cube is outside), the top of the scale, so every sampled texel of the signed texture is
// blue and of the unsigned one red.
TEST(Texture, ObjMtlAndPngOfEveryFace) {
  Scratch s;
  const std::string a = s.write("a.ply", ply_ascii(cube())), b = s.write("b.ply", ply_ascii(cube(1.1)));
  RunResult r = run_metro(a + " " + b + " -q -l1 -bs --color " + s.path("t.obj"));
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string obj = read_file(s.path("t.obj"));
  EXPECT_EQ(lines_starting(obj, "v ").size(), 8u);
  EXPECT_EQ(lines_starting(obj, "vt ").size(), 36u);  // three per face
  EXPECT_EQ(lines_starting(obj, "f ").size(), 12u);
  ASSERT_EQ(lines_starting(obj, "mtllib t.mtl").size(), 1u);
  const std::string mtl = read_file(s.path("t.mtl"));
  const auto maps = lines_starting(mtl, "map_Kd ");
  ASSERT_GE(maps.size(), 1u);
  for (const auto& m : maps) EXPECT_EQ(read_file(s.path(m.substr(7))).substr(1, 3), "PNG") << m;
  for (const auto& vt : lines_starting(obj, "vt ")) {
    double u = -1, v = -1;
    std::istringstream(vt.substr(3)) >> u >> v;
    EXPECT_GE(u, 0);
    EXPECT_LE(u, 1);
    EXPECT_GE(v, 0);
    EXPECT_LE(v, 1);
  }
  // The texels: blue (+0.05 at the top of the signed scale) wherever a sample is.
  RunResult p = run_python("import open3d as o3d, numpy as np\nim = np.asarray(o3d.io.read_image('" + s.path(maps[0].substr(7)) +
                              "'))\nblue = np.all(im[:, :, :3] == [0, 0, 255], axis=2).sum()\n"
                              "red = np.all(im[:, :, :3] == [255, 0, 0], axis=2).sum()\nprint(blue > 1000, red)\n");
  EXPECT_EQ(p.out, "True 0\n") << p.err;
}

TEST(Texture, PlyWithTextureCoordinatesAndItsPages) {
  Scratch s;
  const std::string a = s.write("a.ply", ply_ascii(cube())), b = s.write("b.ply", ply_ascii(cube(1.1)));
  RunResult r = run_metro(a + " " + b + " -q -l1 -b --color " + s.path("t.ply"));
  ASSERT_EQ(r.code, 0) << r.err;
  const PlyColumns ply = read_ply_columns(s.path("t.ply"));
  EXPECT_EQ(ply.vertices, 8u);
  EXPECT_EQ(ply.faces, 12u);
  bool texture_file = false, texcoord = false;
  for (const auto& line : ply.header) {
    if (line.rfind("comment TextureFile t_0.png", 0) == 0) texture_file = true;
    if (line.find("texcoord") != std::string::npos) texcoord = true;
  }
  EXPECT_TRUE(texture_file);
  EXPECT_TRUE(texcoord);
  EXPECT_EQ(read_file(s.path("t_0.png")).substr(1, 3), "PNG");
}

// Faces of many sizes (a grid with random row and column widths, 1 to 12 units) packed
// into the atlas: the pages' texels are at least 70% used (not black), the last page
// cropped to its blocks (0.5.0 packed shelves in face order into whole 4096 x 4096 pages).
TEST(Texture, AtlasPagesAreMostlyUsed) {
  Scratch s;
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> width(1, 12);
  std::vector<double> xs{0}, ys{0};
  for (int i = 0; i < 40; ++i) xs.push_back(xs.back() + width(rng)), ys.push_back(ys.back() + width(rng));
  PolyMesh a, b;
  for (double z : {0.0, 0.5})
    for (double y : ys)
      for (double x : xs) (z == 0 ? a : b).vertices.push_back({x, y, z});
  const auto n = static_cast<std::uint32_t>(xs.size());
  for (std::uint32_t j = 0; j + 1 < n; ++j)
    for (std::uint32_t i = 0; i + 1 < n; ++i) a.faces.push_back({j * n + i, j * n + i + 1, (j + 1) * n + i + 1, (j + 1) * n + i});
  b.faces = a.faces;
  const std::string pa = s.write("a.ply", ply_ascii(a)), pb = s.write("b.ply", ply_ascii(b));
  RunResult r = run_metro(pa + " " + pb + " -q -n 3000000 -b --color " + s.path("t.obj"));
  ASSERT_EQ(r.code, 0) << r.err;
  RunResult p = run_python("import open3d as o3d, numpy as np, glob\nused = total = 0\nfor f in glob.glob('" + s.path("t_*.png") +
                           "'):\n    im = np.asarray(o3d.io.read_image(f))\n    used += np.any(im[:, :, :3] != 0, axis=2).sum()\n"
                           "    total += im.shape[0] * im.shape[1]\nprint('%.3f' % (used / total))\n");
  ASSERT_FALSE(p.out.empty()) << p.err;
  EXPECT_GE(std::stod(p.out), 0.70) << p.out;
  std::printf("atlas texels used: %s", p.out.c_str());
  // Every UV within its page.
  for (const auto& vt : lines_starting(read_file(s.path("t.obj")), "vt ")) {
    double u = -1, v = -1;
    std::istringstream(vt.substr(3)) >> u >> v;
    ASSERT_TRUE(u >= 0 && u <= 1 && v >= 0 && v <= 1) << vt;
  }
}

TEST(Texture, RandomSamplingHasNoRasterToTexture) {
  Scratch s;
  const std::string a = s.write("a.ply", ply_ascii(cube())), b = s.write("b.ply", ply_ascii(cube(1.1)));
  RunResult r = run_metro(a + " " + b + " -q -r -bs --color " + s.path("t.obj"));
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("-r"), std::string::npos) << r.err;
}

}  // namespace
