#!/usr/bin/python3
"""The reference mean distance of a mesh to another: N uniform random points on MESH
(Open3D's sample_points_uniformly, area-proportional), their distances to OTHER with
Open3D's RaycastingScene, and the mean, RMS and max of those, with the mean's standard
error. The figure metro's area-weighted mean is held against (docs/performance.md).

    mean_open3d.py MESH OTHER [N] [SEED]      (N default 20,000,000; in blocks of 2,000,000)
"""
import sys
import time

import numpy as np
import open3d as o3d


def main():
    mesh_path, other_path = sys.argv[1], sys.argv[2]
    n = int(float(sys.argv[3])) if len(sys.argv) > 3 else 20_000_000
    seed = int(sys.argv[4]) if len(sys.argv) > 4 else 1
    o3d.utility.random.seed(seed)
    mesh = o3d.io.read_triangle_mesh(mesh_path)
    other = o3d.t.geometry.TriangleMesh.from_legacy(o3d.io.read_triangle_mesh(other_path))
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(other)
    t0 = time.perf_counter()
    block = 2_000_000
    total = total2 = 0.0
    dmax = 0.0
    done = 0
    while done < n:
        k = min(block, n - done)
        pts = np.asarray(mesh.sample_points_uniformly(number_of_points=k).points, dtype=np.float32)
        d = scene.compute_distance(o3d.core.Tensor(pts)).numpy().astype(np.float64)
        total += d.sum()
        total2 += (d * d).sum()
        dmax = max(dmax, float(d.max()))
        done += k
    mean = total / n
    rms = (total2 / n) ** 0.5
    stderr = ((total2 / n - mean * mean) / n) ** 0.5
    print(f"points\t{n}\nmean\t{mean:.6e}\nmean_stderr\t{stderr:.2e}\nrms\t{rms:.6e}\nmax\t{dmax:.6e}\n"
          f"seconds\t{time.perf_counter() - t0:.1f}")


if __name__ == "__main__":
    main()
