"""Plans from Python are the command line's plans; trajectories, verification, threads."""

import json
import threading

import numpy as np
import pytest

import bomp


def scene_path(scene_dir, i):
    return scene_dir / f"scene_{i:03d}.json"


def test_generated_scenes_equal_the_cli_files(scene_dir, generated):
    for i, s in enumerate(generated):
        on_disk = json.loads(scene_path(scene_dir, i).read_text())
        assert s.to_dict() == on_disk
        assert s.heightmap.shape == (30, 40)
        assert s.depth.shape == (480, 640) and s.depth.dtype == np.float64
        assert s.rgb.shape == (480, 640, 3) and s.rgb.dtype == np.uint8
        assert s.instances.shape == (480, 640)
        # The depth is what the written PNG holds: whole millimetres.
        np.testing.assert_allclose(np.round(s.depth * 1000.0) / 1000.0, s.depth, rtol=0, atol=1e-12)


def test_plan_equals_the_cli_plan(cli, scene_dir, feasible_index, planner, tmp_path):
    path = scene_path(scene_dir, feasible_index)
    out = tmp_path / "trajectory.json"
    cli("plan", "--scene", path, "--out", out)
    from_cli = json.loads(out.read_text())

    result = planner.plan(bomp.Scene.from_json(path))
    assert result.status == "solved" and result.solved
    t = result.trajectory
    n = 6
    assert t.q.shape == (t.horizon + 1, n) == t.v.shape == t.a.shape
    assert t.j.shape == (t.horizon, n)
    assert t.t_step == from_cli["t_step"]
    for k in "qvaj":
        np.testing.assert_array_equal(getattr(t, k), np.array(from_cli[k]), err_msg=k)
    assert t.duration == pytest.approx(t.t_step * t.horizon)
    m = result.metrics
    assert m["warm_start"] == from_cli["metrics"]["warm_start"]
    assert m["qp_solves"] == from_cli["metrics"]["qp_solves"]
    assert result.elapsed_s > 0.0


def test_in_memory_scene_plans_as_its_file(scene_dir, generated, feasible_index, planner):
    a = planner.plan(generated[feasible_index]).trajectory
    b = planner.plan(bomp.Scene.from_json(scene_path(scene_dir, feasible_index))).trajectory
    np.testing.assert_array_equal(a.q, b.q)
    assert a.t_step == b.t_step


def test_trajectory_round_trip_and_samples(generated, feasible_index, planner, tmp_path):
    t = planner.plan(generated[feasible_index]).trajectory
    path = tmp_path / "t.json"
    t.to_json(path)
    for back in (bomp.Trajectory.from_json(path), bomp.Trajectory.from_json(t.to_dict()),
                 bomp.Trajectory.from_json(t.to_json())):
        for k in "qvaj":
            np.testing.assert_array_equal(getattr(back, k), getattr(t, k))
        assert back.t_step == t.t_step
    q = t.sample(0.008)
    times = t.sample_times(0.008)
    assert q.shape == (len(times), 6)
    assert times[0] == 0.0 and times[-1] == pytest.approx(t.duration)
    np.testing.assert_allclose(q[0], t.q[0], atol=1e-12)
    np.testing.assert_allclose(q[-1], t.q[-1], atol=1e-9)
    v = t.sample(0.008, what="v")
    np.testing.assert_allclose(v[0], 0.0, atol=1e-12)
    # Velocity is the derivative of position: a central difference agrees.
    dq = (q[2:] - q[:-2]) / (2 * 0.008)
    np.testing.assert_allclose(dq[: len(times) - 3], v[1 : len(times) - 2], atol=2e-3)


def test_verify_passes_and_fails_a_corrupted_trajectory(generated, feasible_index, planner):
    scene = generated[feasible_index]
    t = planner.plan(scene).trajectory
    report = bomp.verify(scene, t)
    assert report["passed"], [c for c in report["checks"] if not c["passed"]]
    names = {c["name"] for c in report["checks"]}
    assert {"dynamics", "jerk"} <= names

    doc = t.to_dict()
    doc["q"][8][1] += 0.05  # a knot off its jerk-integrated value
    bad = bomp.verify(scene, bomp.Trajectory.from_json(doc))
    assert not bad["passed"]
    failed = {c["name"] for c in bad["checks"] if not c["passed"]}
    assert "dynamics" in failed


def test_plan_joints(planner, generated, feasible_index):
    scene = generated[feasible_index]
    from_scene = planner.plan(scene).trajectory
    start, goal = from_scene.q[0], from_scene.q[-1]
    r = planner.plan_joints(start, goal, heightmap=scene.heightmap)
    assert r.status in {"solved", "start_in_collision"}
    # Without the height map (an empty bin) and with a small box on the tool it is solved.
    r = planner.plan_joints(
        start, goal, box={"size": [0.1, 0.08, 0.05], "pose": [0, 0, 0.026, 0, 0, 0, 1]}
    )
    assert r.solved, r.detail
    np.testing.assert_allclose(r.trajectory.q[0], start, atol=1e-9)
    np.testing.assert_allclose(r.trajectory.q[-1], goal, atol=1e-5)
    np.testing.assert_allclose(r.trajectory.v[[0, -1]], 0.0, atol=1e-5)


def test_fk_ik_round_trip():
    q = np.array([0.3, -1.2, 1.4, -1.8, -1.57, 0.2])
    pose = bomp.fk(q)
    assert pose.shape == (7,)
    sols = bomp.ik(pose)
    assert sols["solutions"].shape[1] == 6
    assert any(np.allclose(s, q, atol=1e-6) for s in sols["solutions"])
    for s in sols["solutions"]:
        p = bomp.fk(s)
        np.testing.assert_allclose(p[:3], pose[:3], atol=1e-6)
        assert abs(np.dot(p[3:], pose[3:])) == pytest.approx(1.0, abs=1e-9)  # q and -q
    assert sols["preferred"].shape == (6,)


def test_two_threads_plan_as_one(generated, planner):
    feasible = [s for s in generated if s.grasp_feasible][:2]
    assert len(feasible) == 2
    alone = [planner.plan(s).trajectory for s in feasible]
    together = [None, None]

    def work(k):
        together[k] = planner.plan(feasible[k]).trajectory

    threads = [threading.Thread(target=work, args=(k,)) for k in range(2)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    for a, b in zip(alone, together):
        np.testing.assert_array_equal(a.q, b.q)
        assert a.t_step == b.t_step


def test_plot_writes_a_picture(generated, feasible_index, planner, tmp_path):
    r = planner.plan(generated[feasible_index])
    out = tmp_path / "plan.png"
    r.plot(out)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_example_writes_a_picture(tmp_path):
    import pathlib
    import subprocess
    import sys

    example = pathlib.Path(__file__).resolve().parents[1] / "examples" / "plan_one.py"
    out = tmp_path / "plan_one.png"
    run = subprocess.run(
        [sys.executable, str(example), "--out", str(out)], capture_output=True, text=True
    )
    assert run.returncode == 0, run.stderr
    assert "verified" in run.stdout
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
