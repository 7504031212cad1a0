"""Step an EKF from your own loop, as in a notebook: the robot, its odometry and its
range-bearing sensor are simulated here in numpy, and every step goes to `slam.Filter`;
the filter's pose and 3-sigma bounds are printed as it goes, and its final error against
the robot's true pose.

    python examples/python/live_ekf.py
"""

import math
import sys

import numpy as np

import slam

SIGMA_V, SIGMA_W = 0.2, math.radians(3.0)  # odometry noise
SIGMA_R, SIGMA_B = 0.2, math.radians(1.0)  # sensor noise
LANDMARKS = np.array([[10.0, -2.0], [15.0, 10.0], [3.0, 15.0], [-5.0, 20.0], [-5.0, 5.0], [-10.0, 15.0]])


def main() -> int:
    rng = np.random.default_rng(0)
    # An empty log carries the models, their noise and the start; the steps come live.
    empty = np.zeros((0, 2))
    log = slam.Log.from_arrays([], empty, [], motion_noise=(SIGMA_V, SIGMA_W), sensor_noise=(SIGMA_R, SIGMA_B))
    ekf = slam.Filter(log, "ekf")
    truth = np.zeros(3)
    dt = 0.1
    for k in range(1, 401):
        v, w = 1.0, 0.1
        # The robot drives the commanded arc; the odometry reports it with noise.
        truth = truth + np.array([v * dt * math.cos(truth[2] + w * dt / 2), v * dt * math.sin(truth[2] + w * dt / 2), w * dt])
        odometry = [v + SIGMA_V * rng.standard_normal(), w + SIGMA_W * rng.standard_normal(), dt]
        rows = []
        for i, (lx, ly) in enumerate(LANDMARKS):
            dx, dy = lx - truth[0], ly - truth[1]
            r = math.hypot(dx, dy)
            if r < 12.0:
                b = math.remainder(math.atan2(dy, dx) - truth[2], 2 * math.pi)
                rows.append([r + SIGMA_R * rng.standard_normal(), b + SIGMA_B * rng.standard_normal(), i])
        ekf.step(k * dt, odometry, np.array(rows).reshape(-1, 3))
        if k % 100 == 0:
            pose, cov = ekf.pose, ekf.covariance
            assert pose is not None and cov is not None
            bounds = 3.0 * np.sqrt(np.diag(cov))
            print(f"t = {k * dt:5.1f} s: x = {pose[0]:7.3f} +- {bounds[0]:.3f}, y = {pose[1]:7.3f} +- {bounds[1]:.3f}, landmarks {len(ekf.landmarks())}")
    pose = ekf.pose
    assert pose is not None
    error = math.hypot(pose[0] - truth[0], pose[1] - truth[1])
    print(f"final position error {error:.3f} m")
    return 0


if __name__ == "__main__":
    sys.exit(main())
