#pragma once
// Paths as the reports print them.

#include <string>

namespace metro {

// The last component of a path: "dir/bunny.ply" -> "bunny.ply".
inline std::string base_name(const std::string& path) {
  const auto s = path.find_last_of('/');
  return s == std::string::npos ? path : path.substr(s + 1);
}

}  // namespace metro
