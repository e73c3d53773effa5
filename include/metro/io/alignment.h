#pragma once
// Registration files (--align, docs/formats.md "Registration"): where each scan of a set
// goes. A Stanford .conf ("bmesh FILE tx ty tz qi qj qk qr" lines) or a MeshLab .mlp
// project (<MLMesh filename="FILE"> with its <MLMatrix44>); an input finds its placement
// by its file name.

#include <cstdint>
#include <string>
#include <vector>

#include "metro/io/mesh_reader.h"

namespace metro {

struct Placement {
  std::string file;  // as the registration file names it
  Transform transform;
  std::uint64_t line = 0;  // where
};

// Every placement of `path`, in file order. UsageError naming the file and the line for a
// malformed one, or a file with none.
std::vector<Placement> read_alignment(const std::string& path);

// The placement of `mesh` (matched by file name, directories aside), or null.
const Placement* placement_of(const std::vector<Placement>& all, const std::string& mesh);

}  // namespace metro
