"""GTSAM's Pose2SLAMExample_g2o workflow with this package: read a 2-D g2o file, anchor
the first pose, optimize with Levenberg-Marquardt, print the chi2, write the result, and
the marginal covariance of the last pose. `gtsam_pose2slam_g2o.py` beside it does the same
with GTSAM.

    python examples/python/pose2slam_g2o.py ../shared/data/pose_graph_2d/M3500.g2o out.g2o
"""

import sys
from typing import List

import slam


def main(argv: List[str]) -> int:
    if len(argv) < 2:
        print(__doc__)
        return 2
    graph, initial = slam.read_graph(argv[1])
    # The optimizer holds the first pose fixed (the gauge); no prior is needed.
    result = slam.optimize(graph, initial, solver="lm")
    print(f"chi2 {result.initial_chi2:.6f} -> {result.chi2:.6f} in {result.iterations} iterations ({result.termination})")
    ids, _ = result.values.poses2()
    covariance = slam.marginals(graph, result.values).pose2(ids[-1])
    print(f"covariance of pose {ids[-1]} (x, y, theta):\n{covariance}")
    if len(argv) > 2:
        slam.write_g2o(argv[2], graph, result.values)
        print(f"wrote {argv[2]}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
