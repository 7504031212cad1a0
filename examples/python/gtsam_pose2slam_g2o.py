"""The same workflow as `pose2slam_g2o.py`, with GTSAM (PyPI `gtsam`), for comparison: GTSAM
needs a prior to fix the gauge, and reports its error as half the sum of squared whitened
residuals of its own objective (the data README's convention C2).

    python examples/python/gtsam_pose2slam_g2o.py ../shared/data/pose_graph_2d/M3500.g2o out.g2o
"""

import sys
from typing import List

import gtsam
import numpy as np


def main(argv: List[str]) -> int:
    if len(argv) < 2:
        print(__doc__)
        return 2
    graph, initial = gtsam.readG2o(argv[1], False)
    graph.add(gtsam.PriorFactorPose2(0, initial.atPose2(0), gtsam.noiseModel.Diagonal.Sigmas(np.full(3, 1e-6))))
    params = gtsam.LevenbergMarquardtParams()
    optimizer = gtsam.LevenbergMarquardtOptimizer(graph, initial, params)
    result = optimizer.optimize()
    print(f"error {graph.error(initial):.6f} -> {graph.error(result):.6f} in {optimizer.iterations()} iterations")
    last = max(gtsam.utilities.allPose2s(result).keys())
    covariance = gtsam.Marginals(graph, result).marginalCovariance(last)
    print(f"covariance of pose {last} (body frame x, y, theta):\n{covariance}")
    if len(argv) > 2:
        gtsam.writeG2o(graph, result, argv[2])
        print(f"wrote {argv[2]}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
