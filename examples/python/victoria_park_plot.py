"""Run a back end on Victoria Park (the raw encoder and laser files, no landmark ids) and
plot its path, the GPS fixes and the map with each landmark's 2-sigma covariance ellipse.

    python examples/python/victoria_park_plot.py [BACKEND] [OUT.png]   (default: ekf, victoria_park.png)

The dataset comes from `$SLAM_DATA_DIR` or `../shared/data` (see the repository README).
"""

import sys
from typing import List

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Ellipse

import slam


def ellipse(center: "np.ndarray", covariance: "np.ndarray", sigmas: float = 2.0) -> Ellipse:
    """The `sigmas`-sigma ellipse of a 2x2 covariance."""
    values, vectors = np.linalg.eigh(covariance)
    angle = float(np.degrees(np.arctan2(vectors[1, 1], vectors[0, 1])))
    width, height = 2.0 * sigmas * np.sqrt(np.maximum(values[::-1], 0.0))
    return Ellipse((float(center[0]), float(center[1])), float(width), float(height), angle=angle, fill=False, lw=0.6, color="tab:red")


def aligned(gps: "np.ndarray", poses: "np.ndarray") -> "np.ndarray":
    """The GPS fixes moved into the estimate's frame by the rigid motion that best fits
    them to the path at the same times (Kabsch / Umeyama, without scale): the alignment the
    ATE is computed after."""
    x = np.interp(gps[:, 0], poses[:, 0], poses[:, 1])
    y = np.interp(gps[:, 0], poses[:, 0], poses[:, 2])
    a, b = gps[:, 1:3], np.column_stack([x, y])
    ca, cb = a.mean(axis=0), b.mean(axis=0)
    u, _, vt = np.linalg.svd((a - ca).T @ (b - cb))
    d = np.sign(np.linalg.det(u @ vt))
    rotation = (u @ np.diag([1.0, d]) @ vt).T
    result: "np.ndarray" = (a - ca) @ rotation.T + cb
    return result


def main(argv: List[str]) -> int:
    backend = argv[1] if len(argv) > 1 else "ekf"
    out = argv[2] if len(argv) > 2 else "victoria_park.png"
    log = slam.load_dataset("victoria-park")
    result = slam.run(log, backend)
    print(f"{backend}: ATE {result.metrics['ate_rmse']:.2f} m against GPS, {len(result.landmarks)} landmarks")
    fig, ax = plt.subplots(figsize=(8, 8))
    gps = log.truth_poses()
    if gps is not None:
        fixes = aligned(gps, result.poses)
        ax.plot(fixes[:, 0], fixes[:, 1], ".", ms=1.5, color="tab:green", label="GPS (aligned)")
    ax.plot(result.poses[:, 1], result.poses[:, 2], lw=0.8, color="tab:blue", label=backend)
    ax.plot(result.landmarks[:, 1], result.landmarks[:, 2], "+", ms=3, color="tab:red", label="landmarks")
    for landmark, covariance in zip(result.landmarks, result.landmark_covariances):
        if np.isfinite(covariance).all():
            ax.add_patch(ellipse(landmark[1:], covariance))
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend()
    fig.savefig(out, dpi=150)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
