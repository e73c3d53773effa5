#pragma once
// metro's version and those of the libraries it was built with.

#include <string>

namespace metro {

// "0.1.0"
const char* version();
// One "name version" line per library: Embree, OpenVDB, HDF5, Boost, TBB, libpng.
std::string library_versions();

}  // namespace metro
