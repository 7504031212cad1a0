"""Back ends from Python: the library's numbers (equal to `slam run` of the same build),
association by name with the ids withheld, a filter stepped from a Python loop, errors."""

import json
import math
import pathlib
import subprocess
import sys
import tempfile

import numpy as np
import pytest

import slam


def cli_run(slam_bin, *args):
    out = subprocess.run([str(slam_bin), "run", *args, "--json"], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize(
    "backend,assoc",
    [("ekf", None), ("ekf", "jcbb"), ("fastslam2", "ml"), ("graph", None), ("ekf-graph", None), ("odometry", None)],
)
def test_a_run_equals_the_slam_command(slam_bin, backend, assoc):
    log = slam.simulate("loop", seed=3)
    # The command's --seed seeds both the scenario and the back end.
    result = slam.run(log, backend=backend, assoc=assoc, particles=50, seed=3)
    args = ["--backend", backend, "--scenario", "loop", "--seed", "3", "--particles", "50"]
    if assoc:
        args += ["--assoc", assoc]
    cli = cli_run(slam_bin, *args)
    for name in ("ate_rmse", "landmark_rmse", "rpe_translation", "nees_mean"):
        ours, theirs = result.metrics[name], cli[name]
        if theirs is None:
            assert ours is None, name
        else:
            assert ours == pytest.approx(theirs, rel=1e-12, abs=1e-15), name
    assert result.poses.shape == (len(log) + 1, 4)
    assert result.poses[0, 0] == 0.0


def test_truth_and_a_log_file_round_trip(tmp_path):
    log = slam.simulate("loop", seed=1)
    truth = log.truth_poses()
    assert truth is not None and truth.shape[1] == 4
    landmarks = log.truth_landmarks()
    assert landmarks is not None and landmarks.shape == (8, 3)
    path = tmp_path / "loop.json"
    log.write(path)
    again = slam.read_log(path)
    a, b = slam.run(log, "ekf"), slam.run(again, "ekf")
    assert a.metrics == b.metrics


def test_a_filter_stepped_from_python_is_the_run():
    # The loop world stepped by hand with the log's own steps (controls as [v, omega, dt],
    # observations as [range, bearing, id]) ends where `run` ends.
    log = slam.simulate("loop", seed=4)
    whole = slam.run(log, "ekf")
    f = slam.Filter(log, "ekf")
    steps = json.loads(_log_json(log))["steps"]
    for s in steps:
        control = s.get("control")
        values = None
        if control is not None:
            assert control["kind"] == "velocity"
            values = [control["v"], control["omega"], control["dt"]]
        obs = np.array([[o["z"][0], o["z"][1], o["id"] if o["id"] is not None else -1] for o in s["observations"]]).reshape(-1, 3)
        f.step(s["time"], values, obs)
    np.testing.assert_allclose(f.poses(), whole.poses, rtol=0, atol=1e-12)
    assert f.covariance is not None and f.covariance.shape == (3, 3)
    assert f.landmarks().shape == (8, 3)
    # A step back in time is refused and changes nothing.
    before = f.pose
    with pytest.raises(slam.SlamError, match="time"):
        f.step(0.0, None, None)
    assert f.pose == before


def _log_json(log):
    with tempfile.TemporaryDirectory() as d:
        p = pathlib.Path(d) / "log.json"
        log.write(p)
        return p.read_text()


def test_the_ids_are_withheld_for_a_named_strategy():
    log = slam.simulate("loop", seed=5)
    known = slam.run(log, "ekf")
    unknown = slam.run(log, "ekf", assoc="mahalanobis")
    assert known.metrics["matched_landmarks"] == 8
    # Without ids the map is scored by position; the loop world's 8 landmarks are found.
    assert unknown.metrics["matched_landmarks"] == 8
    assert unknown.metrics["ate_rmse"] < 0.5


def test_bad_names_raise():
    log = slam.simulate("loop")
    with pytest.raises(slam.SlamError, match="back end"):
        slam.run(log, "kalman")
    with pytest.raises(slam.SlamError, match="jcbb"):
        slam.run(log, "ekf", assoc="jcb")
    with pytest.raises(slam.SlamError):
        slam.simulate("moon")
    with pytest.raises(slam.SlamError):
        slam.read_log("/nonexistent/log.json")


def test_existence_and_p0_are_the_commands_flags(slam_bin):
    # FastSLAM 2.0 with sampled association, negative evidence with the detection weight,
    # and a new-landmark likelihood: the numbers of `slam run` with the same flags.
    log = slam.simulate("loop", seed=3)
    settings = dict(existence="4,0.45,-1,0.59", p0=1e-4)
    result = slam.run(log, "fastslam2", assoc="ml-sampled", particles=30, seed=3, **settings)
    cli = cli_run(
        slam_bin,
        *["--backend", "fastslam2", "--scenario", "loop", "--seed", "3", "--particles", "30"],
        *["--assoc", "ml-sampled", "--existence", settings["existence"], "--p0", "1e-4"],
    )
    for name in ("ate_rmse", "landmark_rmse", "landmarks"):
        assert result.metrics[name] == pytest.approx(cli[name], rel=1e-12), name
    plain = slam.run(log, "fastslam2", assoc="ml-sampled", particles=30, seed=3)
    assert plain.metrics["ate_rmse"] != result.metrics["ate_rmse"]
    # A filter stepped from Python takes them too.
    slam.Filter(log, "fastslam2", assoc="ml-sampled", particles=30, **settings)
    with pytest.raises(slam.SlamError, match="HALF_ANGLE"):
        slam.run(log, "fastslam2", assoc="ml", existence="4,7,-1")
    with pytest.raises(slam.SlamError, match="p0"):
        slam.run(log, "fastslam2", assoc="ml", p0=-1.0)
    with pytest.raises(slam.SlamError, match="negative evidence"):
        slam.run(log, "ekf", assoc="jcbb", existence="4,0.45,-1")
    with pytest.raises(slam.SlamError, match="jcbb"):
        slam.Filter(log, "ekf", assoc="jcbb", p0=1e-4)


def test_hypotheses_are_the_commands_flag(slam_bin):
    # The EKF's bank of association hypotheses with the detection weight: the numbers of
    # `slam run --hypotheses` with the same flags; another back end refuses it.
    log = slam.simulate("loop", seed=3)
    settings = dict(existence="20,3.1,-1,0.99", hypotheses=4)
    result = slam.run(log, "ekf", assoc="jcbb", **settings)
    cli = cli_run(
        slam_bin,
        *["--backend", "ekf", "--scenario", "loop", "--seed", "3", "--assoc", "jcbb"],
        *["--existence", settings["existence"], "--hypotheses", "4"],
    )
    for name in ("ate_rmse", "landmark_rmse", "landmarks"):
        assert result.metrics[name] == pytest.approx(cli[name], rel=1e-12), name
    slam.Filter(log, "ekf", assoc="jcbb", **settings)
    with pytest.raises(slam.SlamError, match="hypotheses"):
        slam.run(log, "fastslam2", assoc="ml", hypotheses=4)
    with pytest.raises(slam.SlamError, match="capacity 0"):
        slam.run(log, "ekf", assoc="jcbb", hypotheses=0)


def test_merge_is_the_commands_flag(slam_bin):
    # FastSLAM 2.0's merge of landmarks the sensor cannot tell apart: the numbers of
    # `slam run --merge` with the same flags, fewer landmarks than without it; a bad gate and
    # a back end without it are refused with the reason.
    log = slam.simulate("loop", seed=3)
    result = slam.run(log, "fastslam2", assoc="ml-sampled", particles=20, seed=3, merge=4.0)
    cli = cli_run(
        slam_bin,
        *["--backend", "fastslam2", "--scenario", "loop", "--seed", "3", "--assoc", "ml-sampled"],
        *["--particles", "20", "--merge", "4"],
    )
    for name in ("ate_rmse", "landmark_rmse", "landmarks"):
        assert result.metrics[name] == pytest.approx(cli[name], rel=1e-12), name
    unmerged = slam.run(log, "fastslam2", assoc="ml-sampled", particles=20, seed=3)
    assert result.metrics["landmarks"] < unmerged.metrics["landmarks"]
    slam.Filter(log, "fastslam2", assoc="ml-sampled", merge=4.0)
    with pytest.raises(slam.SlamError, match="merge"):
        slam.run(log, "fastslam2", assoc="ml-sampled", merge=-1.0)
    with pytest.raises(slam.SlamError, match="merge"):
        slam.run(log, "ekf", assoc="jcbb", merge=4.0)


def test_a_log_from_numpy_arrays_runs_as_the_simulated_one():
    # The loop world's steps as arrays (v, omega per step; range, bearing, id per
    # observation) with the loop's models: the EKF's estimate is the simulated log's, up to
    # the round-off of the intervals recomputed from the times.
    log = slam.simulate("loop", seed=6)
    steps = json.loads(_log_json(log))["steps"]
    times = [s["time"] for s in steps]
    controls = np.array([[s["control"]["v"], s["control"]["omega"]] if s["control"] else [np.nan, np.nan] for s in steps])
    observations = [
        np.array([[o["z"][0], o["z"][1], o["id"]] for o in s["observations"]]).reshape(-1, 3) for s in steps
    ]
    rebuilt = slam.Log.from_arrays(
        times, controls, observations, motion_noise=(0.5, math.radians(10)), sensor_noise=(0.3, math.radians(2)),
        start_time=0.0,
    )
    assert len(rebuilt) == len(log) and rebuilt.truth_poses() is None
    ours, reference = slam.run(rebuilt, "ekf"), slam.run(log, "ekf")
    np.testing.assert_allclose(ours.poses, reference.poses, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ours.landmarks, reference.landmarks, rtol=0, atol=1e-9)
    # Without ids (the third column dropped) the default association is JCBB.
    unknown = slam.Log.from_arrays(
        times, controls, [o[:, :2] for o in observations], motion_noise=(0.5, math.radians(10)),
        sensor_noise=(0.3, math.radians(2)), start_time=0.0,
    )
    assert slam.run(unknown, "ekf").landmarks.shape == (8, 3)
    with pytest.raises(slam.SlamError, match="controls"):
        slam.Log.from_arrays(times, controls[:-1], observations, (0.5, 0.1), (0.3, 0.03))
    # A third motion number is the heading variance per radian turned; it is kept in the log.
    turning = slam.Log.from_arrays(times, controls, observations, (0.5, 0.1, 0.02), (0.3, 0.03))
    assert json.loads(_log_json(turning))["motion"]["turn_variance"] == 0.02
    with pytest.raises(slam.SlamError, match="motion_noise"):
        slam.Log.from_arrays(times, controls, observations, (0.5, 0.1, 0.02, 1.0), (0.3, 0.03))
    with pytest.raises(slam.SlamError, match="turn_variance"):
        slam.Log.from_arrays(times, controls, observations, (0.5, 0.1, -1.0), (0.3, 0.03))
    with pytest.raises(slam.SlamError):
        slam.Log.from_arrays([0.2, 0.1], [[1.0, 0.0], [1.0, 0.0]], [np.zeros((0, 2))] * 2, (0.5, 0.1), (0.3, 0.03))


def test_metrics_of_arrays_are_the_runs():
    log = slam.simulate("loop", seed=2)
    for backend, assoc in [("ekf", None), ("ekf", "jcbb"), ("graph", None)]:
        result = slam.run(log, backend, assoc=assoc)
        covariances = result.pose_covariances if backend == "ekf" else None
        again = slam.evaluate(log, result.poses, covariances, result.landmarks, ids_withheld=assoc is not None)
        assert again == result.metrics, backend
    ekf = slam.run(log, "ekf")
    assert ekf.pose_covariances.shape == (len(log) + 1, 3, 3)
    assert ekf.landmark_covariances.shape == (8, 2, 2)
    assert np.isfinite(ekf.landmark_covariances).all()
    with pytest.raises(slam.SlamError, match="4 columns"):
        slam.evaluate(log, np.zeros((3, 3)))


def test_the_live_ekf_example_tracks_its_robot():
    script = pathlib.Path(__file__).resolve().parents[3] / "examples" / "python" / "live_ekf.py"
    run = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, check=True)
    last = run.stdout.strip().splitlines()[-1]
    error = float(last.split()[-2])
    # 40 m of driving with 0.2 m/s of odometry noise: dead reckoning drifts by metres.
    assert error < 0.5, run.stdout
    assert run.stdout.count("landmarks 6") >= 1, run.stdout


def test_nees_of_an_ekf_over_monte_carlo_runs_is_inside_its_bounds():
    # The EKF's final pose NEES on `loop` over 20 seeds, averaged, against the 95% band for
    # 20 runs of a 3-dof quantity; and the NEES by hand on one row.
    values = []
    for seed in range(20):
        log = slam.simulate("loop", seed=seed)
        result = slam.run(log, "ekf")
        truth = log.truth_poses()
        assert truth is not None
        e = truth[-1, 1:4] - result.poses[-1, 1:4]
        e[2] = math.remainder(e[2], 2 * math.pi)
        values.append(slam.normalized_squared_error(e[None, :], result.pose_covariances[-1:])[0])
        if seed == 0:
            by_hand = e @ np.linalg.solve(result.pose_covariances[-1], e)
            assert values[0] == pytest.approx(by_hand, rel=1e-10)
    lower, upper = slam.chi_square_bounds(3, 20)
    assert 0.0 < lower < 3.0 < upper
    assert lower <= float(np.mean(values)) <= upper, np.mean(values)
    with pytest.raises(slam.SlamError, match="row 0"):
        slam.normalized_squared_error([[1.0, 0.0]], [[[1.0, 0.0], [0.0, -1.0]]])
