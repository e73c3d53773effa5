// metro_gen: synthetic range scans of any size, written as they are generated (memory is
// independent of the mesh size), for metro's tests, benchmarks and default demo.
//
//   metro_gen heightfield --faces N [--coarse-faces M --coarse C.ply] [--noise S]
//                         [--shuffle] [--seed K] [--ascii] -o SCAN.ply
//   metro_gen sphere      --faces N [--radius R] [--bumps A] [--noise S] [...] -o S.ply
//   metro_gen plane       --faces N [--z Z] [--size L] -o P.ply
//
// heightfield: z = f(x, y) over [0, 100]^2 (a few smooth hills and ripples, amplitude
//   about 6), one vertex per grid point plus Gaussian noise of deviation S along z (the
//   scanner's line of sight; default 0.02), two triangles a grid cell, normals up (+z).
// sphere: a UV sphere of radius R (default 50) displaced by smooth bumps of relative
//   amplitude A (default 0.05) plus noise along the normal; closed and outward-facing.
// plane: the flat square [0, L]^2 at height Z, no noise (exact answers: two planes
//   dz apart are dz apart everywhere).
// --coarse writes the same surface without noise on a grid with about M faces: the
//   "simplified version" to compare against.
// --shuffle writes the vertices in a pseudo-random order (a bijective Feistel permutation,
//   so nothing is held in memory): faces then reference vertices all over the file, the
//   hard case of out-of-core dereferencing. Faces stay in grid order.
// Output is binary little-endian PLY (float x y z; uchar count, int indices), or ascii
// with --ascii. Noise is a counter-based hash of (seed, vertex): the same file every time.

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

namespace {

[[noreturn]] void usage(const std::string& msg) {
  std::fprintf(stderr,
               "metro_gen: error: %s\n"
               "usage: metro_gen heightfield|sphere|plane --faces N [--coarse-faces M --coarse C.ply]\n"
               "                 [--noise S] [--shuffle] [--seed K] [--radius R] [--bumps A] [--z Z]\n"
               "                 [--size L] [--ascii] -o OUT.ply\n"
               "example: metro_gen heightfield --faces 40000000 --shuffle --coarse-faces 180000 \\\n"
               "                   --coarse coarse.ply -o scan.ply\n",
               msg.c_str());
  std::exit(1);
}

std::uint64_t mix(std::uint64_t x) {  // splitmix64's finalizer
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

// Standard normal from two hashed uniforms (Box-Muller).
double gauss(std::uint64_t seed, std::uint64_t i) {
  std::uint64_t a = mix(seed * 0x632be59bd9b4e019ull ^ mix(i)), b = mix(a ^ 0x5851f42d4c957f2dull);
  double u1 = (static_cast<double>(a >> 11) + 1.0) / 9007199254740993.0;
  double u2 = static_cast<double>(b >> 11) / 9007199254740992.0;
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2 * M_PI * u2);
}

// A bijection of [0, n): a 4-round Feistel network on the next even power of two,
// cycle-walked into range.
class Permutation {
public:
  Permutation(std::uint64_t n, std::uint64_t seed) : n_(n), seed_(seed) {
    bits_ = 2;
    while ((std::uint64_t(1) << bits_) < n) bits_ += 2;
    half_ = bits_ / 2;
    mask_ = (std::uint64_t(1) << half_) - 1;
  }
  std::uint64_t forward(std::uint64_t x) const {
    do x = round_trip(x, false);
    while (x >= n_);
    return x;
  }
  std::uint64_t inverse(std::uint64_t x) const {
    do x = round_trip(x, true);
    while (x >= n_);
    return x;
  }

private:
  std::uint64_t f(std::uint64_t r, int k) const { return mix(r ^ mix(seed_ + static_cast<std::uint64_t>(k))) & mask_; }
  std::uint64_t round_trip(std::uint64_t x, bool inv) const {
    std::uint64_t l = x >> half_, r = x & mask_;
    if (!inv) {
      for (int k = 0; k < 4; ++k) {
        std::uint64_t t = r;
        r = l ^ f(r, k);
        l = t;
      }
    } else {
      for (int k = 3; k >= 0; --k) {
        std::uint64_t t = l;
        l = r ^ f(l, k);
        r = t;
      }
    }
    return (l << half_) | r;
  }
  std::uint64_t n_, seed_;
  int bits_, half_;
  std::uint64_t mask_;
};

struct Params {
  std::string kind, out, coarse;
  std::uint64_t faces = 0, coarse_faces = 0, seed = 1;
  double noise = -1, radius = 50, bumps = 0.05, z = 0, size = 100;
  bool shuffle = false, ascii = false;
};

double terrain(double x, double y) {
  // Smooth hills and ripples over [0, 100]^2.
  double h = 4.0 * std::exp(-((x - 30) * (x - 30) + (y - 40) * (y - 40)) / 300.0) +
             3.0 * std::exp(-((x - 70) * (x - 70) + (y - 65) * (y - 65)) / 150.0) +
             0.8 * std::sin(0.21 * x) * std::cos(0.17 * y) + 0.3 * std::sin(0.9 * x + 0.4 * y);
  return h;
}

double sphere_bumps(const double n[3]) {
  return std::sin(5 * n[0]) * std::cos(4 * n[1]) * std::sin(3 * n[2] + 1) + 0.5 * std::sin(11 * n[0] * n[1]);
}

// Grid geometry: either a height field / plane (nx x ny vertices) or a UV sphere.
class Surface {
public:
  Surface(const Params& p, std::uint64_t faces, bool noisy) : p_(p), noisy_(noisy) {
    if (p.kind == "sphere") {
      // faces = 2 nlon (nlat - 1): choose nlat = nlon / 2.
      nlon_ = std::max<std::uint64_t>(8, static_cast<std::uint64_t>(std::llround(std::sqrt(static_cast<double>(faces)))));
      nlat_ = std::max<std::uint64_t>(3, nlon_ / 2);
      vertices_ = 2 + (nlat_ - 1) * nlon_;
      faces_ = 2 * nlon_ * (nlat_ - 1);
    } else {
      std::uint64_t cells = std::max<std::uint64_t>(1, faces / 2);
      nx_ = static_cast<std::uint64_t>(std::llround(std::sqrt(static_cast<double>(cells)))) + 1;
      if (nx_ < 2) nx_ = 2;
      ny_ = std::max<std::uint64_t>(2, cells / (nx_ - 1) + 1);
      vertices_ = nx_ * ny_;
      faces_ = 2 * (nx_ - 1) * (ny_ - 1);
    }
  }
  std::uint64_t vertices() const { return vertices_; }
  std::uint64_t faces() const { return faces_; }

  void vertex(std::uint64_t i, float out[3]) const {
    double noise = noisy_ ? p_.noise * gauss(p_.seed, i) : 0.0;
    if (p_.kind == "sphere") {
      double n[3];
      if (i == 0) n[0] = 0, n[1] = 0, n[2] = 1;
      else if (i == vertices_ - 1) n[0] = 0, n[1] = 0, n[2] = -1;
      else {
        std::uint64_t ring = (i - 1) / nlon_ + 1, k = (i - 1) % nlon_;
        double th = M_PI * static_cast<double>(ring) / static_cast<double>(nlat_);
        double ph = 2 * M_PI * static_cast<double>(k) / static_cast<double>(nlon_);
        n[0] = std::sin(th) * std::cos(ph);
        n[1] = std::sin(th) * std::sin(ph);
        n[2] = std::cos(th);
      }
      double r = p_.radius * (1 + p_.bumps * sphere_bumps(n)) + noise;
      for (int a = 0; a < 3; ++a) out[a] = static_cast<float>(r * n[a]);
      return;
    }
    std::uint64_t ix = i % nx_, iy = i / nx_;
    double x = p_.size * static_cast<double>(ix) / static_cast<double>(nx_ - 1);
    double y = p_.size * static_cast<double>(iy) / static_cast<double>(ny_ - 1);
    double z = p_.kind == "plane" ? p_.z : terrain(x, y) + noise;
    out[0] = static_cast<float>(x);
    out[1] = static_cast<float>(y);
    out[2] = static_cast<float>(z);
  }

  // Triangle f's vertex indices (before the permutation), counterclockwise seen from
  // outside (+z for the height field).
  void face(std::uint64_t f, std::uint64_t v[3]) const {
    if (p_.kind == "sphere") {
      std::uint64_t last = vertices_ - 1;
      if (f < nlon_) {  // north cap
        v[0] = 0;
        v[1] = 1 + f;
        v[2] = 1 + (f + 1) % nlon_;
        return;
      }
      f -= nlon_;
      std::uint64_t bands = nlat_ - 2;
      if (f < 2 * nlon_ * bands) {
        std::uint64_t band = f / (2 * nlon_), k = (f / 2) % nlon_, kk = (k + 1) % nlon_;
        std::uint64_t a = 1 + band * nlon_ + k, b = 1 + band * nlon_ + kk;
        std::uint64_t c = a + nlon_, d = b + nlon_;
        if (f % 2 == 0) v[0] = a, v[1] = c, v[2] = d;
        else v[0] = a, v[1] = d, v[2] = b;
        return;
      }
      f -= 2 * nlon_ * bands;  // south cap
      std::uint64_t base = 1 + (nlat_ - 2) * nlon_;
      v[0] = last;
      v[1] = base + (f + 1) % nlon_;
      v[2] = base + f;
      return;
    }
    std::uint64_t cell = f / 2, cx = cell % (nx_ - 1), cy = cell / (nx_ - 1);
    std::uint64_t a = cy * nx_ + cx, b = a + 1, c = a + nx_, d = c + 1;
    // Alternate the diagonal so that the mesh has no preferred direction.
    bool alt = (cx + cy) % 2;
    if (!alt) {
      if (f % 2 == 0) v[0] = a, v[1] = b, v[2] = d;
      else v[0] = a, v[1] = d, v[2] = c;
    } else {
      if (f % 2 == 0) v[0] = a, v[1] = b, v[2] = c;
      else v[0] = b, v[1] = d, v[2] = c;
    }
  }

private:
  const Params& p_;
  bool noisy_;
  std::uint64_t nx_ = 0, ny_ = 0, nlat_ = 0, nlon_ = 0, vertices_ = 0, faces_ = 0;
};

void write(const Surface& s, const Params& p, const std::string& path, bool shuffle, double noise) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) usage("cannot write " + path + ": " + std::strerror(errno));
  static std::vector<char> buf(std::size_t(8) << 20);
  std::setvbuf(f, buf.data(), _IOFBF, buf.size());
  std::fprintf(f,
               "ply\nformat %s 1.0\ncomment metro_gen %s faces %llu seed %llu noise %g%s\n"
               "element vertex %llu\nproperty float x\nproperty float y\nproperty float z\n"
               "element face %llu\nproperty list uchar int vertex_indices\nend_header\n",
               p.ascii ? "ascii" : "binary_little_endian", p.kind.c_str(), static_cast<unsigned long long>(s.faces()),
               static_cast<unsigned long long>(p.seed), noise, shuffle ? " shuffled" : "",
               static_cast<unsigned long long>(s.vertices()), static_cast<unsigned long long>(s.faces()));
  if (s.vertices() >= (std::uint64_t(1) << 31)) usage("too many vertices for int indices");
  Permutation perm(s.vertices(), p.seed * 7919 + 17);
  for (std::uint64_t k = 0; k < s.vertices(); ++k) {
    float v[3];
    s.vertex(shuffle ? perm.inverse(k) : k, v);
    if (p.ascii) std::fprintf(f, "%.9g %.9g %.9g\n", v[0], v[1], v[2]);
    else std::fwrite(v, sizeof v, 1, f);
  }
  for (std::uint64_t t = 0; t < s.faces(); ++t) {
    std::uint64_t v[3];
    s.face(t, v);
    std::int32_t idx[3];
    for (int a = 0; a < 3; ++a) idx[a] = static_cast<std::int32_t>(shuffle ? perm.forward(v[a]) : v[a]);
    if (p.ascii) {
      std::fprintf(f, "3 %d %d %d\n", idx[0], idx[1], idx[2]);
    } else {
      unsigned char rec[13];
      rec[0] = 3;
      std::memcpy(rec + 1, idx, 12);
      std::fwrite(rec, sizeof rec, 1, f);
    }
  }
  if (std::fclose(f) != 0) usage("cannot write " + path + ": " + std::strerror(errno));
  std::fprintf(stderr, "metro_gen: %s: %llu vertices, %llu faces\n", path.c_str(),
               static_cast<unsigned long long>(s.vertices()), static_cast<unsigned long long>(s.faces()));
}

}  // namespace

int main(int argc, char** argv) {
  Params p;
  if (argc < 2) usage("which surface? heightfield, sphere or plane");
  p.kind = argv[1];
  if (p.kind == "-h" || p.kind == "--help") usage("help");
  if (p.kind != "heightfield" && p.kind != "sphere" && p.kind != "plane") usage("unknown surface '" + p.kind + "'");
  auto num = [&](int& i) {
    if (i + 1 >= argc) usage(std::string(argv[i]) + " needs a value");
    char* end = nullptr;
    double v = std::strtod(argv[++i], &end);
    if (!end || *end || !std::isfinite(v)) usage(std::string("bad number '") + argv[i] + "'");
    return v;
  };
  for (int i = 2; i < argc; ++i) {
    std::string a = argv[i];
    if (a == "--faces") p.faces = static_cast<std::uint64_t>(num(i));
    else if (a == "--coarse-faces") p.coarse_faces = static_cast<std::uint64_t>(num(i));
    else if (a == "--coarse" && i + 1 < argc) p.coarse = argv[++i];
    else if (a == "--noise") p.noise = num(i);
    else if (a == "--seed") p.seed = static_cast<std::uint64_t>(num(i));
    else if (a == "--radius") p.radius = num(i);
    else if (a == "--bumps") p.bumps = num(i);
    else if (a == "--z") p.z = num(i);
    else if (a == "--size") p.size = num(i);
    else if (a == "--shuffle") p.shuffle = true;
    else if (a == "--ascii") p.ascii = true;
    else if ((a == "-o" || a == "--out") && i + 1 < argc) p.out = argv[++i];
    else usage("unknown option '" + a + "'");
  }
  if (p.out.empty()) usage("give the output file: -o OUT.ply");
  if (p.faces < 2) usage("--faces must be at least 2");
  if (!p.coarse.empty() && p.coarse_faces < 2) usage("--coarse needs --coarse-faces M");
  if (p.noise < 0) p.noise = p.kind == "plane" ? 0.0 : 0.02;
  write(Surface(p, p.faces, true), p, p.out, p.shuffle, p.noise);
  if (!p.coarse.empty()) write(Surface(p, p.coarse_faces, false), p, p.coarse, false, 0.0);
  return 0;
}
