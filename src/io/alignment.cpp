// Registration files (alignment.h): Stanford .conf and MeshLab .mlp.

#include "metro/io/alignment.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include "metro/core/error.h"
#include "metro/core/parse_number.h"
#include "metro/core/paths.h"

namespace metro {

namespace {

[[noreturn]] void bad(const std::string& path, std::uint64_t line, const std::string& what) {
  throw UsageError(path + ": line " + std::to_string(line) + ": " + what);
}

// "bmesh FILE tx ty tz qi qj qk qr" (and "mesh ..."): p' = R(q)^T p + t, the placement
// under which Stanford's registered copies of the bunny scans were made from their
// images (docs/formats.md, "Registration").
std::vector<Placement> read_conf(const std::string& path, std::istream& in) {
  std::vector<Placement> out;
  std::string line;
  for (std::uint64_t n = 1; std::getline(in, line); ++n) {
    std::istringstream w(line);
    std::string key;
    if (!(w >> key) || (key != "bmesh" && key != "mesh")) continue;  // camera, comments
    Placement p;
    double v[7];
    if (!(w >> p.file)) bad(path, n, key + " without a file name");
    for (double& x : v) {
      std::string t;
      if (!(w >> t) || !parse_double(t, x) || !std::isfinite(x))
        bad(path, n, key + " " + p.file + ": expected tx ty tz qi qj qk qr (7 numbers)");
    }
    const double tx = v[0], ty = v[1], tz = v[2];
    double qi = v[3], qj = v[4], qk = v[5], qr = v[6];
    const double len = std::sqrt(qi * qi + qj * qj + qk * qk + qr * qr);
    if (!(len > 0)) bad(path, n, key + " " + p.file + ": a zero quaternion");
    qi /= len, qj /= len, qk /= len, qr /= len;
    // R(q), then its transpose into the matrix's linear part.
    const double r[9] = {1 - 2 * (qj * qj + qk * qk), 2 * (qi * qj - qk * qr),     2 * (qi * qk + qj * qr),
                         2 * (qi * qj + qk * qr),     1 - 2 * (qi * qi + qk * qk), 2 * (qj * qk - qi * qr),
                         2 * (qi * qk - qj * qr),     2 * (qj * qk + qi * qr),     1 - 2 * (qi * qi + qj * qj)};
    p.transform.m = {r[0], r[3], r[6], tx, r[1], r[4], r[7], ty, r[2], r[5], r[8], tz, 0, 0, 0, 1};
    p.line = n;
    out.push_back(p);
  }
  return out;
}

// <MLMesh ... filename="F" ...> <MLMatrix44> 16 numbers </MLMatrix44>: p' = M p.
std::vector<Placement> read_mlp(const std::string& path, const std::string& text) {
  std::vector<Placement> out;
  auto line_of = [&](std::size_t at) {
    const auto end = text.begin() + static_cast<std::ptrdiff_t>(at);
    return static_cast<std::uint64_t>(std::count(text.begin(), end, '\n') + 1);
  };
  for (std::size_t at = text.find("<MLMesh"); at != std::string::npos; at = text.find("<MLMesh", at + 1)) {
    const std::size_t end = text.find('>', at);
    const std::string tag = text.substr(at, end == std::string::npos ? std::string::npos : end - at);
    const std::size_t f = tag.find("filename=\"");
    if (f == std::string::npos) bad(path, line_of(at), "an MLMesh without a filename");
    Placement p;
    p.file = tag.substr(f + 10, tag.find('"', f + 10) - f - 10);
    p.line = line_of(at);
    const std::size_t m0 = text.find("<MLMatrix44>", at), close = text.find("</MLMesh>", at);
    if (m0 == std::string::npos || (close != std::string::npos && m0 > close))
      bad(path, p.line, "MLMesh " + p.file + " has no MLMatrix44");
    const std::size_t m1 = text.find("</MLMatrix44>", m0);
    if (m1 == std::string::npos) bad(path, line_of(m0), "an MLMatrix44 that does not end");
    try {
      p.transform = Transform::parse(text.substr(m0 + 12, m1 - m0 - 12), "MLMesh " + p.file);
    } catch (const UsageError& e) {
      bad(path, line_of(m0), e.what());
    }
    out.push_back(p);
  }
  return out;
}

}  // namespace

std::vector<Placement> read_alignment(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw UsageError(path + ": --align: cannot open the registration file");
  std::stringstream text;
  text << in.rdbuf();
  const std::string t = text.str();
  std::vector<Placement> out;
  if (t.find("<MeshLabProject") != std::string::npos || t.find("<MLMesh") != std::string::npos) {
    out = read_mlp(path, t);
  } else {
    std::istringstream lines(t);
    out = read_conf(path, lines);
  }
  if (out.empty())
    throw UsageError(path + ": --align: no placement in it (a Stanford .conf has bmesh lines, a MeshLab .mlp MLMesh "
                     "elements)");
  return out;
}

const Placement* placement_of(const std::vector<Placement>& all, const std::string& mesh) {
  const std::string name = base_name(mesh);
  for (const Placement& p : all)
    if (base_name(p.file) == name) return &p;
  return nullptr;
}

}  // namespace metro
