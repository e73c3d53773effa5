#include "metro/core/version.h"

#include <embree3/rtcore_config.h>
#include <hdf5.h>
#include <png.h>
#include <openvdb/version.h>
#include <oneapi/tbb/version.h>

#include <boost/version.hpp>
#include <string>

#ifndef METRO_VERSION
#define METRO_VERSION "0.0.0"
#endif

namespace metro {

const char* version() { return METRO_VERSION; }

std::string library_versions() {
  std::string boost = std::to_string(BOOST_VERSION / 100000) + "." + std::to_string(BOOST_VERSION / 100 % 1000) + "." +
                      std::to_string(BOOST_VERSION % 100);
  std::string hdf5 = std::to_string(H5_VERS_MAJOR) + "." + std::to_string(H5_VERS_MINOR) + "." + std::to_string(H5_VERS_RELEASE);
  return std::string("Embree ") + RTC_VERSION_STRING + "\n" + "OpenVDB " + OPENVDB_LIBRARY_VERSION_STRING + "\n" +
         "HDF5 " + hdf5 + "\n" + "Boost " + boost + "\n" + "TBB " + TBB_VERSION_STRING + "\n" + "libpng " +
         PNG_LIBPNG_VER_STRING + "\n";
}

}  // namespace metro
