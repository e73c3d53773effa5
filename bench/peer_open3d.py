#!/usr/bin/python3
"""Open3D's RaycastingScene.compute_distance on the very points metro sampled.

    peer_open3d.py RUN.h5 SIDE MESH THREADS

Reads the samples of SIDE (forward or backward) from a metro run file, computes their
distances to MESH (the side's other mesh) with Open3D (Debian's python3-open3d), times it
with THREADS threads (0: all), and prints one tab-separated line: side, threads, points,
seconds, points/s, the largest difference from metro's distances (Open3D works in float
with Embree, metro in double), or the error if Open3D fails.
"""
import sys
import time

import h5py
import numpy as np
import open3d as o3d


def main():
    run, side, mesh_path, threads = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
    with h5py.File(run, "r") as f:
        pts = f[side + "/samples/position"][:]
        metro_d = np.abs(f[side + "/samples/distance"][:])
    legacy = o3d.io.read_triangle_mesh(mesh_path)
    mesh = o3d.t.geometry.TriangleMesh.from_legacy(legacy)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(mesh)
    query = o3d.core.Tensor(pts.astype(np.float32))
    scene.compute_distance(query[:1000], nthreads=threads)  # builds the BVH outside the timing
    t0 = time.perf_counter()
    d = scene.compute_distance(query, nthreads=threads).numpy()
    dt = time.perf_counter() - t0
    diff = float(np.max(np.abs(d.astype(np.float64) - metro_d)))
    print(f"{side}\t{threads}\t{len(pts)}\t{dt:.3f}\t{len(pts) / dt:.0f}\t{diff:.3g}")


if __name__ == "__main__":
    main()
