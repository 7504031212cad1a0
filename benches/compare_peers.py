#!/usr/bin/env python3
"""Pose-graph solve times of `slam optimize` beside the peers of ../shared/peers, in one run.

    python3 benches/compare_peers.py [--runs 3] [--peers gtsam,g2o-gn,factrs,apex] [FILE ...]

For every file (default: M3500, intel, ais2klinik, sphere2500, torus3D) and run, the loop
is `for run: for file: for solver`, so machine noise hits every solver in the same window.
Each solver writes its optimized vertices (`--out`); every output is re-scored with
`slam optimize OUT --max-iterations 0 --json`, i.e. the g2o chi2 (the data README's
convention C1) of the poses it returned, so all rows are compared on one objective. The
table gives the best solve time of the runs (the library's own `solve_s`: optimizer
construction plus the solve, without loading), the iterations and that chi2.

torus3D is solved from the chordal initialization: from the file's vertices every solver
stops in a local minimum (data README 3.4). The chordal values are written once by `slam
optimize --init chordal --max-iterations 0 --out`, and every solver, `slam` included,
starts from that file. For every 3-D file the rows `slam+chordal` and `slam-1e-5+chordal`
run `slam optimize --init chordal` on the original file, with the initialization's time
added (the whole way from the file's values to the optimum), and `gtsam+chordal` is GTSAM's
own pipeline on the original file (`benches/gtsam_chordal.py`: `InitializePose3` then LM,
both timed).
`slam-1e-5` is `slam optimize` with GTSAM's stopping rule (relative decrease below 1e-5)
instead of its own (1e-10).

Needs the release binary (`cargo build --release`), the Python peers
(`pip install gtsam==4.3.0 g2opy numpy`) and, for factrs and apex, the peer-bench binary
built from ../shared/peers/rust (set PEER_BENCH to its path).
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DATA = os.environ.get("SLAM_DATA_DIR", os.path.join(ROOT, "..", "shared", "data"))
PEERS_DIR = os.path.join(ROOT, "..", "shared", "peers")
SLAM = os.path.join(ROOT, "target", "release", "slam")
PEER_BENCH = os.environ.get("PEER_BENCH", os.path.join(PEERS_DIR, "rust", "target", "release", "peer-bench"))
DEFAULT_FILES = [
    "pose_graph_2d/M3500.g2o",
    "pose_graph_2d/intel.g2o",
    "pose_graph_2d/ais2klinik.g2o",
    "pose_graph_3d/sphere2500.g2o",
    "pose_graph_3d/torus3D.g2o",
]
CHORDAL = {"torus3D.g2o"}


def last_json(text):
    return json.loads(text.strip().splitlines()[-1])


def solver_command(name, path, out):
    py = sys.executable
    if name.startswith("slam"):
        base, _, init = name.partition("+")
        cmd = [SLAM, "optimize", path, "--json", "--allow-unconverged", "--out", out]
        if base == "slam-gn":
            cmd += ["--solver", "gn"]
        if base == "slam-1e-5":
            # GTSAM's default stopping rule: relative decrease below 1e-5.
            cmd += ["--relative-tolerance", "1e-5"]
        return cmd + (["--init", init] if init else [])
    if name == "gtsam+chordal":
        return [py, os.path.join(ROOT, "benches", "gtsam_chordal.py"), path, "--out", out]
    if name == "gtsam":
        return [py, os.path.join(PEERS_DIR, "gtsam_bench.py"), path, "--out", out]
    if name == "g2o-gn":
        return [py, os.path.join(PEERS_DIR, "g2o_bench.py"), path, "--gn", "--out", out]
    return [PEER_BENCH, "--peer", name, path, "--out", out]


def is_3d(path):
    """True for a g2o file of SE(3) poses (its first vertex is `VERTEX_SE3:QUAT`)."""
    with open(path) as f:
        for line in f:
            if line.startswith("VERTEX"):
                return line.startswith("VERTEX_SE3")
    return False


def chi2_of(path):
    r = subprocess.run([SLAM, "optimize", path, "--max-iterations", "0", "--json"], capture_output=True, text=True)
    return last_json(r.stdout)["initial_chi2"] if r.returncode == 0 else None


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("files", nargs="*")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--peers", default="gtsam,g2o-gn,factrs,apex")
    a = ap.parse_args()
    files = [f if os.path.exists(f) else os.path.join(DATA, f) for f in (a.files or DEFAULT_FILES)]
    peers = a.peers.split(",")
    tmp = tempfile.mkdtemp(prefix="slam-peers-")
    starts = {}
    for f in files:
        name = os.path.basename(f)
        if name in CHORDAL:
            start = os.path.join(tmp, "chordal-" + name)
            subprocess.run([SLAM, "optimize", f, "--init", "chordal", "--max-iterations", "0", "--out", start],
                           capture_output=True, check=True)
            starts[f] = start
    def solvers_of(f):
        with_gtsam = ["gtsam+chordal"] if "gtsam" in peers else []
        if os.path.basename(f) in CHORDAL:
            return ["slam", "slam-1e-5", "slam+chordal", "slam-1e-5+chordal"] + peers + with_gtsam
        if is_3d(f):
            return ["slam", "slam-gn", "slam-1e-5", "slam+chordal", "slam-1e-5+chordal"] + peers + with_gtsam
        return ["slam", "slam-gn", "slam-1e-5"] + peers

    best = {}
    for run in range(a.runs):
        for f in files:
            name = os.path.basename(f)
            for s in solvers_of(f):
                with_init = s.endswith("+chordal")
                source = f if with_init else starts.get(f, f)
                out = os.path.join(tmp, f"{s}-{name}")
                r = subprocess.run(solver_command(s, source, out), capture_output=True, text=True)
                if r.returncode != 0:
                    best.setdefault((name, s), {"status": "failed: " + r.stderr.strip()[-120:]})
                    continue
                j = last_json(r.stdout)
                seconds = j.get("solve_s") or j.get("solve_seconds")
                if with_init:
                    seconds += j.get("init_seconds", j.get("init_s"))
                row = best.setdefault((name, s), {"seconds": seconds, "iterations": j.get("iterations"), "out": out})
                if "seconds" in row and seconds < row["seconds"]:
                    row.update(seconds=seconds, iterations=j.get("iterations"))
                print(f"run {run + 1} {name} {s}: {seconds:.4f} s", file=sys.stderr)
    print("| file | solver | iterations | solve s (best of %d) | chi2 (g2o) | vs slam |" % a.runs)
    print("|---|---|---:|---:|---:|---:|")
    for f in files:
        name = os.path.basename(f)
        ours = best.get((name, "slam"), {}).get("seconds")
        for s in solvers_of(f):
            row = best.get((name, s))
            if row is None:
                continue
            if "seconds" not in row:
                print(f"| {name} | {s} | - | - | - | {row['status']} |")
                continue
            chi2 = chi2_of(row["out"])
            ratio = f"{row['seconds'] / ours:.2f}x" if ours else "-"
            chi2_text = "-" if chi2 is None else f"{chi2:.6f}"
            print(f"| {name} | {s} | {row['iterations']} | {row['seconds']:.4f} | {chi2_text} | {ratio} |")


if __name__ == "__main__":
    main()
