#!/usr/bin/env python3
"""GTSAM's own pipeline for a 3-D pose graph that needs an initialization: its chordal
initialization (`gtsam.InitializePose3.initialize`, Carlone et al., ICRA 2015), then
Levenberg-Marquardt with default parameters from those values, both timed.

    python3 benches/gtsam_chordal.py FILE.g2o [--out OUT.g2o]

The problem is set up as ../shared/peers/gtsam_bench.py sets it up (gtsam.readG2o, a prior
on the lowest pose at its file value with variances 1e-6 (rotation) and 1e-4
(translation)), so that `benches/compare_peers.py` can put GTSAM's initialization plus
solve beside `slam optimize --init chordal`. Prints one JSON line: `init_s` (the chordal
initialization), `solve_s` (optimizer construction plus optimize()), `iterations`; `--out`
writes the optimized vertices and the input's edges for scoring.
"""
import argparse
import json
import time

import gtsam


def write_vertices_and_edges(path_in, path_out, values):
    with open(path_out, "w") as out:
        for k in sorted(values.keys()):
            p = values.atPose3(k)
            t, q = p.translation(), p.rotation().toQuaternion()
            out.write("VERTEX_SE3:QUAT %d %.17g %.17g %.17g %.17g %.17g %.17g %.17g\n"
                      % (k, t[0], t[1], t[2], q.x(), q.y(), q.z(), q.w()))
        with open(path_in) as f:
            out.writelines(line if line.endswith("\n") else line + "\n" for line in f if line.startswith("EDGE"))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("file")
    ap.add_argument("--out")
    a = ap.parse_args()
    graph, initial = gtsam.readG2o(a.file, True)
    first = min(initial.keys())
    prior = gtsam.noiseModel.Diagonal.Variances([1e-6, 1e-6, 1e-6, 1e-4, 1e-4, 1e-4])
    graph.add(gtsam.PriorFactorPose3(first, initial.atPose3(first), prior))

    t0 = time.perf_counter()
    start = gtsam.InitializePose3.initialize(graph)
    init_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    optimizer = gtsam.LevenbergMarquardtOptimizer(graph, start, gtsam.LevenbergMarquardtParams())
    result = optimizer.optimize()
    solve_s = time.perf_counter() - t0
    if a.out:
        write_vertices_and_edges(a.file, a.out, result)
    print(json.dumps({"peer": "gtsam+chordal", "file": a.file, "init_s": init_s, "solve_s": solve_s,
                      "iterations": optimizer.iterations()}))


if __name__ == "__main__":
    main()
