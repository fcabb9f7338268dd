#!/usr/bin/env python3
"""Time Open3D's voxel down-sampling (0.1 m) of the points `cargo bench --bench memory` wrote to
target/memory_bench_points.bin, on one thread, median of runs:
  OMP_NUM_THREADS=1 python scripts/bench_open3d.py [--runs 5]
"""
import argparse
import json
import statistics
import time

import numpy as np
import open3d as o3d


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--points", default="target/memory_bench_points.bin")
    ap.add_argument("--runs", type=int, default=5)
    args = ap.parse_args()
    xyz = np.fromfile(args.points, dtype="<f4").reshape(-1, 3).astype(np.float64)
    times = []
    for r in range(args.runs + 1):
        t = time.perf_counter()
        pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(xyz))
        down = pcd.voxel_down_sample(0.1)
        s = time.perf_counter() - t
        if r:
            times.append(s)
    print(json.dumps({"points": len(xyz), "voxels": len(down.points), "open3d": o3d.__version__,
                      "voxel_down_sample_ms": 1e3 * statistics.median(times), "runs": args.runs}))


if __name__ == "__main__":
    main()
