"""Graphs from Python: the library's numbers, closed-form checks, GTSAM agreement, errors,
and the GIL released during a solve."""

import json
import math
import pathlib
import subprocess
import sys
import threading

import numpy as np
import pytest

import slam


def test_a_consistent_graph_has_the_composed_poses_and_zero_chi2():
    # Three poses, exact odometry and a prior on the first: the optimum is the composition
    # of the measurements, with chi2 0, from any start.
    graph = slam.Graph()
    info = np.diag([100.0, 100.0, 400.0])
    graph.add_prior(0, [1.0, 2.0, 0.3], info)
    graph.add_between(0, 1, [2.0, 0.0, math.pi / 2], info)
    graph.add_between(1, 2, [1.0, 1.0, -0.5], info)
    values = slam.Values()
    for i in range(3):
        values.insert_pose2(i, np.zeros(3))
    result = slam.optimize(graph, values)
    assert result.converged, result.termination
    assert result.chi2 < 1e-20
    # x1 = x0 (+) (2, 0, pi/2); x2 = x1 (+) (1, 1, -0.5), composed by hand.
    x0 = np.array([1.0, 2.0, 0.3])
    c, s = math.cos(0.3), math.sin(0.3)
    x1 = np.array([1.0 + 2.0 * c, 2.0 + 2.0 * s, 0.3 + math.pi / 2])
    c1, s1 = math.cos(x1[2]), math.sin(x1[2])
    x2 = np.array([x1[0] + c1 - s1, x1[1] + s1 + c1, x1[2] - 0.5])
    for i, want in enumerate([x0, x1, x2]):
        np.testing.assert_allclose(result.values.pose2(i), want, atol=1e-12)
    ids, poses = result.values.poses2()
    assert ids == [0, 1, 2] and poses.shape == (3, 3)
    # The log has one row per iteration: [iteration, cost, lambda, |dx|, rejected, seconds].
    assert result.log.shape == (result.iterations, 6)
    # The start was not changed.
    np.testing.assert_array_equal(values.pose2(2), np.zeros(3))


def test_the_marginal_of_a_single_prior_is_its_covariance():
    graph = slam.Graph()
    info = np.array([[4.0, 1.0, 0.0], [1.0, 9.0, 0.5], [0.0, 0.5, 25.0]])
    graph.add_prior(7, [0.5, -1.0, 0.2], info)
    values = slam.Values()
    values.insert_pose2(7, [0.5, -1.0, 0.2])
    m = slam.marginals(graph, values)
    np.testing.assert_allclose(m.pose2(7), np.linalg.inv(info), rtol=1e-12)


def test_only_free_variables_have_marginals():
    # No prior: the optimizer anchors pose 0, which then has no marginal; pose 1 has the
    # covariance of the one between factor.
    graph = slam.Graph()
    info = np.diag([4.0, 9.0, 25.0])
    graph.add_between(0, 1, [1.0, 0.0, 0.0], info)
    values = slam.Values()
    values.insert_pose2(0, [0.0, 0.0, 0.0])
    values.insert_pose2(1, [1.0, 0.0, 0.0])
    m = slam.marginals(graph, values)
    with pytest.raises(slam.SlamError, match="fixed"):
        m.pose2(0)
    with pytest.raises(slam.SlamError, match="not in the graph"):
        m.pose2(5)
    np.testing.assert_allclose(m.pose2(1), np.linalg.inv(info), rtol=1e-12)


def test_m3500_equals_the_rust_library(data_file, slam_bin, tmp_path):
    path = data_file("pose_graph_2d/M3500.g2o")
    graph, values = slam.read_graph(path)
    assert len(graph) == 5453 and len(values) == 3500
    result = slam.optimize(graph, values)
    out = tmp_path / "cli.g2o"
    run = subprocess.run(
        [str(slam_bin), "optimize", str(path), "--json", "--out", str(out), "--quiet"],
        capture_output=True,
        text=True,
        check=True,
    )
    cli = json.loads(run.stdout)
    assert cli["iterations"] == result.iterations
    assert result.chi2 == pytest.approx(cli["final_chi2"], rel=1e-12)
    assert result.initial_chi2 == pytest.approx(cli["initial_chi2"], rel=1e-12)
    # The data README's optimum (convention C1, g2o chi2).
    assert result.chi2 == pytest.approx(137.912951, abs=5e-7)
    # The poses the command wrote are the ones the bindings return.
    _, written = slam.read_graph(out)
    _, ours = result.values.poses2()
    _, theirs = written.poses2()
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-9)


def test_m3500_poses_match_gtsam(data_file):
    """GTSAM 4.3 from PyPI (the wheel the peers harness uses) measures a Pose2 between
    factor's error as `Pose2.Logmap(E)`, not g2o's `(E.x, E.y, E.theta)` (checked first, on
    a factor of the file): its BetweenFactorPose2 minimizes another objective, whose
    minimizer is about 1e-5 m from g2o's on M3500. So GTSAM gets the g2o error as a
    `CustomFactor` (with its Jacobians in GTSAM's body-frame tangent: `d e / d E = diag(R(theta_E), 1)`
    times GTSAM's own Jacobians of `between` and `compose`) and solves the same problem
    from the file's start: Levenberg-Marquardt on its own factors, then Gauss-Newton on
    the g2o error; the optimized poses agree to 1e-6."""
    gtsam = pytest.importorskip("gtsam")
    path = data_file("pose_graph_2d/M3500.g2o")
    graph, values = slam.read_graph(path)
    ours = slam.optimize(graph, values)
    g, initial = gtsam.readG2o(str(path), False)
    ids, poses = ours.values.poses2()
    at_ours = gtsam.Values()
    for i, p in zip(ids, poses):
        at_ours.insert(i, gtsam.Pose2(p[0], p[1], p[2]))
    factor = g.at(3000)
    xi, xj = at_ours.atPose2(factor.keys()[0]), at_ours.atPose2(factor.keys()[1])
    e = factor.measured().inverse().compose(xi.inverse().compose(xj))
    np.testing.assert_allclose(factor.unwhitenedError(at_ours), gtsam.Pose2.Logmap(e), atol=1e-15)
    assert abs(gtsam.Pose2.Logmap(e)[0] - e.x()) > 1e-5

    def g2o_error(z):
        z_inverse = z.inverse()

        def error(this, v, jacobians):
            keys = this.keys()
            h1, h2 = np.zeros((3, 3), order="F"), np.zeros((3, 3), order="F")
            between = v.atPose2(keys[0]).between(v.atPose2(keys[1]), h1, h2)
            hz, hb = np.zeros((3, 3), order="F"), np.zeros((3, 3), order="F")
            big_e = z_inverse.compose(between, hz, hb)
            c, s = math.cos(big_e.theta()), math.sin(big_e.theta())
            t = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
            if jacobians is not None:
                jacobians[0] = t @ hb @ h1
                jacobians[1] = t @ hb @ h2
            return np.array([big_e.x(), big_e.y(), big_e.theta()])

        return error

    same = gtsam.NonlinearFactorGraph()
    for k in range(g.size()):
        f = g.at(k)
        same.add(gtsam.CustomFactor(f.noiseModel(), gtsam.KeyVector(list(f.keys())), g2o_error(f.measured())))
    # Our optimizer holds pose 0 (the gauge) where the file has it; GTSAM needs a prior.
    prior = gtsam.PriorFactorPose2(0, initial.atPose2(0), gtsam.noiseModel.Diagonal.Sigmas(np.full(3, 1e-8)))
    same.add(prior)
    g.add(prior)
    # From the file's start, GTSAM's LM on its own factors (C++, no Python call per
    # factor) converges to its objective's minimizer, about 1e-5 m from g2o's. From there,
    # Gauss-Newton steps on the g2o error, each GTSAM's linearization, sparse solve and
    # retraction, until the error stops falling. (GTSAM's optimizer classes take 15-20 s per
    # iteration here with Python factors, against 1 s for the same linearize-and-solve.)
    theirs = gtsam.LevenbergMarquardtOptimizer(g, initial, gtsam.LevenbergMarquardtParams()).optimize()
    error = same.error(theirs)
    for _ in range(10):
        trial = theirs.retract(same.linearize(theirs).optimize())
        new = same.error(trial)
        if new > error:
            break
        theirs, decrease, error = trial, error - new, new
        if decrease <= 1e-14 * error:
            break
    worst = 0.0
    for i, p in zip(ids, poses):
        q = theirs.atPose2(i)
        d = np.array([p[0] - q.x(), p[1] - q.y(), math.remainder(p[2] - q.theta(), 2 * math.pi)])
        worst = max(worst, float(np.abs(d).max()))
    assert worst < 1e-6, worst
    # GTSAM's error is half the chi2 (data README 3.0, C2).
    assert 2.0 * same.error(theirs) == pytest.approx(ours.chi2, rel=1e-9)


def test_sphere2500_reaches_the_reference_chi2(data_file):
    graph, values = slam.read_graph(data_file("pose_graph_3d/sphere2500.g2o"))
    result = slam.optimize(graph, values)
    assert result.initial_chi2 == pytest.approx(2547810.8990, rel=1e-6)
    assert result.chi2 == pytest.approx(727.149667, rel=1e-6)
    ids, poses = result.values.poses3()
    assert len(ids) == 2500 and poses.shape == (2500, 7)
    np.testing.assert_allclose(np.linalg.norm(poses[:, 3:], axis=1), 1.0, atol=1e-12)


def test_a_written_graph_reads_back_with_the_same_chi2(tmp_path):
    graph = slam.Graph()
    graph.add_between(0, 1, [1.0, 0.1, 0.05], np.eye(3) * 10.0)
    graph.add_pose_point(1, 5, [2.0, -1.0], np.eye(2) * 4.0)
    values = slam.Values()
    values.insert_pose2(0, [0.0, 0.0, 0.0])
    values.insert_pose2(1, [0.9, 0.2, 0.0])
    values.insert_point2(5, [3.0, -0.5])
    path = tmp_path / "small.g2o"
    slam.write_g2o(path, graph, values)
    graph2, values2 = slam.read_graph(path)
    assert graph2.chi2(values2) == pytest.approx(graph.chi2(values), rel=1e-12)
    slam.write_tum(tmp_path / "poses.tum", values)
    rows = [line.split() for line in (tmp_path / "poses.tum").read_text().splitlines() if not line.startswith("#")]
    assert len(rows) == 2 and len(rows[0]) == 8


def test_bad_input_raises_slam_error_naming_what_and_where(tmp_path):
    with pytest.raises(slam.SlamError, match="missing.g2o"):
        slam.read_graph(tmp_path / "missing.g2o")
    bad = tmp_path / "bad.g2o"
    bad.write_text("VERTEX_SE2 0 0 0 0\nVERTEX_SE2 1 x 0 0\n")
    with pytest.raises(slam.SlamError, match=r"bad.g2o:2"):
        slam.read_graph(bad)
    graph = slam.Graph()
    with pytest.raises(slam.SlamError, match="needs 3 or 7 numbers"):
        graph.add_between(0, 1, [1.0, 2.0], np.eye(3))
    with pytest.raises(slam.SlamError, match=r"needs shape \(3, 3\)"):
        graph.add_between(0, 1, [1.0, 2.0, 0.0], np.eye(2))
    with pytest.raises(slam.SlamError, match="not positive definite"):
        graph.add_between(0, 1, [1.0, 2.0, 0.0], -np.eye(3))
    with pytest.raises(slam.SlamError, match="not finite"):
        graph.add_prior(0, [math.nan, 0.0, 0.0], np.eye(3))
    graph.add_between(0, 1, [1.0, 0.0, 0.0], np.eye(3))
    values = slam.Values()
    values.insert_pose2(0, [0.0, 0.0, 0.0])
    with pytest.raises(slam.SlamError, match="no initial value"):
        slam.optimize(graph, values)
    with pytest.raises(slam.SlamError, match="solver"):
        slam.optimize(graph, values, solver="newton")
    with pytest.raises(slam.SlamError, match="has no value"):
        values.pose2(5)
    assert issubclass(slam.SlamError, ValueError)


def test_a_python_thread_runs_while_a_graph_is_solved(data_file):
    graph, values = slam.read_graph(data_file("pose_graph_2d/ais2klinik.g2o"))
    ticks = 0
    done = threading.Event()

    def count():
        nonlocal ticks
        while not done.is_set():
            ticks += 1

    thread = threading.Thread(target=count)
    thread.start()
    try:
        before = ticks
        result = slam.optimize(graph, values, solver="gn")
        during = ticks - before
    finally:
        done.set()
        thread.join()
    assert result.converged
    # With the GIL held for the whole solve, the counting thread would stall for it.
    assert during > 1000, during


def test_the_pose2slam_example_prints_the_optimum(data_file, tmp_path):
    script = pathlib.Path(__file__).resolve().parents[3] / "examples" / "python" / "pose2slam_g2o.py"
    out = tmp_path / "out.g2o"
    run = subprocess.run(
        [sys.executable, str(script), str(data_file("pose_graph_2d/M3500.g2o")), str(out)],
        capture_output=True,
        text=True,
        check=True,
    )
    assert "-> 137.912951 in 7 iterations" in run.stdout, run.stdout
    graph, values = slam.read_graph(out)
    assert graph.chi2(values) == pytest.approx(137.912951, abs=1e-5)


def test_marginals_match_gtsam_in_its_tangent_convention():
    """The same consistent problem (exact measurements of a random trajectory with loop
    closures, random SPD informations, a prior on pose 0) in both libraries, linearized at
    the truth. Our 2-D pose marginal is in world-frame increments `[x, y, theta]`; GTSAM's
    is in the body frame of its retraction `x * Exp(d)`. With `T = diag(R(theta), 1)` the
    world-frame increment is `T d`, so `Sigma_gtsam = T^T Sigma_ours T`."""
    gtsam = pytest.importorskip("gtsam")
    rng = np.random.default_rng(1)
    truth = [gtsam.Pose2(0.0, 0.0, 0.0)]
    for _ in range(39):
        step = gtsam.Pose2(1.0 + 0.2 * rng.standard_normal(), 0.1 * rng.standard_normal(), 0.3 * rng.standard_normal())
        truth.append(truth[-1].compose(step))
    edges = [(i, i + 1) for i in range(39)] + [tuple(sorted(rng.choice(40, 2, replace=False))) for _ in range(15)]
    ours, theirs = slam.Graph(), gtsam.NonlinearFactorGraph()
    prior = np.diag([1e4, 1e4, 1e4])
    ours.add_prior(0, [0.0, 0.0, 0.0], prior)
    theirs.add(gtsam.PriorFactorPose2(0, truth[0], gtsam.noiseModel.Gaussian.Information(prior)))
    for i, j in edges:
        a = rng.standard_normal((3, 3))
        info = a @ a.T + np.diag([5.0, 5.0, 20.0])
        z = truth[i].between(truth[j])
        ours.add_between(int(i), int(j), [z.x(), z.y(), z.theta()], info)
        theirs.add(gtsam.BetweenFactorPose2(int(i), int(j), z, gtsam.noiseModel.Gaussian.Information(info)))
    values, at = slam.Values(), gtsam.Values()
    for i, p in enumerate(truth):
        values.insert_pose2(i, [p.x(), p.y(), p.theta()])
        at.insert(i, p)
    assert ours.chi2(values) < 1e-20
    m, gm = slam.marginals(ours, values), gtsam.Marginals(theirs, at)
    for i in range(40):
        c, s = math.cos(truth[i].theta()), math.sin(truth[i].theta())
        t = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        expected = gm.marginalCovariance(i)
        np.testing.assert_allclose(t.T @ m.pose2(i) @ t, expected, rtol=0, atol=1e-6 * np.abs(expected).max())


def test_sphere2500_scored_as_g2o_is_at_or_below_gtsams_optimum(data_file):
    """GTSAM's readG2o weighs 3-D rotations on another scale (data README 3.0, C2), so it
    minimizes another objective; scored the g2o way (C1), its optimum is not below ours."""
    gtsam = pytest.importorskip("gtsam")
    path = data_file("pose_graph_3d/sphere2500.g2o")
    graph, values = slam.read_graph(path)
    ours = slam.optimize(graph, values)
    g, initial = gtsam.readG2o(str(path), True)
    g.add(gtsam.PriorFactorPose3(0, initial.atPose3(0), gtsam.noiseModel.Isotropic.Sigma(6, 1e-6)))
    theirs = gtsam.LevenbergMarquardtOptimizer(g, initial, gtsam.LevenbergMarquardtParams()).optimize()
    rescored = slam.Values()
    for i in range(2500):
        p = theirs.atPose3(i)
        t, q = p.translation(), p.rotation().toQuaternion()
        rescored.insert_pose3(i, [t[0], t[1], t[2], q.x(), q.y(), q.z(), q.w()])
    assert ours.chi2 <= graph.chi2(rescored) * (1 + 1e-12)
    assert ours.chi2 == pytest.approx(727.149667, rel=1e-6)


def test_gnc_finds_the_wrong_loop_closures_added_to_m3500(data_file):
    graph, values = slam.read_graph(data_file("pose_graph_2d/M3500.g2o"))
    clean = slam.optimize(graph, values)
    edges = len(graph)
    rng = np.random.default_rng(7)
    for _ in range(20):
        i, j = sorted(int(k) for k in rng.choice(3500, 2, replace=False))
        wrong = [rng.uniform(-20, 20), rng.uniform(-20, 20), rng.uniform(-math.pi, math.pi)]
        graph.add_between(i, j, wrong, np.diag([44.7, 44.7, 100.0]))
    plain = slam.optimize(graph, values)
    robust = slam.optimize(graph, values, robust="gnc")
    assert sorted(robust.outliers) == list(range(edges, edges + 20))
    assert plain.outliers == []
    _, ours = robust.values.poses2()
    _, reference = clean.values.poses2()
    _, broken = plain.values.poses2()
    assert np.abs(ours[:, :2] - reference[:, :2]).max() < 0.05
    assert np.abs(broken[:, :2] - reference[:, :2]).max() > 1.0
