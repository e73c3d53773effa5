// The peer of metro's certified bound: CGAL 5.5's bounded_error_Hausdorff_distance
// (Sequential_tag) from mesh A to mesh B within an absolute error bound. Prints
// "distance<TAB>seconds", the seconds those of the distance call alone (reading aside).
//
//   cgal_hausdorff A.ply B.ply ERROR_BOUND

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/distance.h>
#include <CGAL/Polygon_mesh_processing/IO/polygon_mesh_io.h>
#include <CGAL/Surface_mesh.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Mesh = CGAL::Surface_mesh<Kernel::Point_3>;
namespace PMP = CGAL::Polygon_mesh_processing;

int main(int argc, char** argv) {
  if (argc != 4) {
    std::fprintf(stderr, "usage: cgal_hausdorff A.ply B.ply ERROR_BOUND\n");
    return 1;
  }
  Mesh a, b;
  if (!PMP::IO::read_polygon_mesh(argv[1], a) || !PMP::IO::read_polygon_mesh(argv[2], b)) {
    std::fprintf(stderr, "cgal_hausdorff: cannot read %s or %s as a triangle mesh\n", argv[1], argv[2]);
    return 2;
  }
  const double bound = std::atof(argv[3]);
  const auto t0 = std::chrono::steady_clock::now();
  const double d = PMP::bounded_error_Hausdorff_distance<CGAL::Sequential_tag>(a, b, bound);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("%.10g\t%.3f\n", d, s);
  return 0;
}
