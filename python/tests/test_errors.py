"""Bad input raises a Python exception with the Rust message, naming what is wrong."""

import json

import numpy as np
import pytest

import bomp

Q = [0.3, -1.2, 1.4, -1.8, -1.57, 0.2]


def test_exception_hierarchy():
    assert issubclass(bomp.InputError, bomp.BompError)
    assert issubclass(bomp.PlanError, bomp.BompError)
    assert issubclass(bomp.BompError, Exception)


def test_missing_and_malformed_scene_files(tmp_path, generated):
    with pytest.raises(bomp.InputError, match="nope.json"):
        bomp.Scene.from_json(tmp_path / "nope.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{ not json")
    with pytest.raises(bomp.InputError, match="bad.json"):
        bomp.Scene.from_json(bad)
    wrong = generated[0].to_dict()
    wrong["format"] = "bomp.scene.v0"
    with pytest.raises(bomp.InputError, match="format"):
        bomp.Scene.from_json(wrong)
    wrong = generated[0].to_dict()
    wrong["boxes"][0]["size"][0] = -0.1
    with pytest.raises(bomp.InputError, match="size"):
        bomp.Scene.from_json(wrong)
    with pytest.raises(ValueError, match="source"):
        bomp.Scene.from_json(42)


def test_a_scene_without_boxes_has_no_pick(generated):
    d = generated[0].to_dict()
    d["boxes"] = []
    d.pop("target_box", None)
    scene = bomp.Scene.from_json(d)
    with pytest.raises(bomp.PlanError, match="no boxes"):
        bomp.Planner(warm_start="linear").plan(scene)


def test_planner_options(tmp_path):
    with pytest.raises(bomp.InputError, match="backend"):
        bomp.Planner(backend="gurobi")
    with pytest.raises(bomp.InputError, match="mode"):
        bomp.Planner(mode="fast")
    with pytest.raises(bomp.InputError, match="warm_start"):
        bomp.Planner(warm_start="magic")
    with pytest.raises(bomp.InputError, match="takes no model"):
        bomp.Planner(warm_start="linear", model=tmp_path / "m.safetensors")
    with pytest.raises(bomp.InputError, match="m.safetensors"):
        bomp.Planner(model=tmp_path / "m.safetensors")
    junk = tmp_path / "junk.safetensors"
    junk.write_bytes(b"\x00" * 64)
    with pytest.raises(bomp.InputError, match="junk.safetensors"):
        bomp.Planner(model=junk)
    with pytest.raises(bomp.InputError, match="workcell"):
        bomp.Workcell.from_toml(tmp_path / "workcell.toml")


def test_array_arguments_name_themselves():
    p = bomp.Planner(warm_start="linear")
    goal = Q
    with pytest.raises(ValueError, match="start: expected shape \\(6\\)"):
        p.plan_joints(Q[:5], goal)
    with pytest.raises(ValueError, match="goal"):
        p.plan_joints(Q, np.zeros((2, 6)))
    with pytest.raises(ValueError, match="start: expected real numbers"):
        p.plan_joints(np.array(["a"] * 6), goal)
    with pytest.raises(ValueError, match="start: expected real numbers"):
        p.plan_joints(np.ones(6, dtype=bool), goal)
    with pytest.raises(ValueError, match="goal: element 2 .* NaN"):
        p.plan_joints(Q, [0, 0, float("nan"), 0, 0, 0])
    with pytest.raises(ValueError, match="heightmap: expected shape \\(30, 40\\)"):
        p.plan_joints(Q, goal, heightmap=np.zeros((40, 30)))
    with pytest.raises(ValueError, match="box: missing 'pose'"):
        p.plan_joints(Q, goal, box={"size": [0.1, 0.1, 0.1]})
    with pytest.raises(bomp.InputError, match="size"):
        p.plan_joints(Q, goal, box={"size": [0.1, -0.1, 0.1], "pose": [0, 0, 0, 0, 0, 0, 1]})
    with pytest.raises(bomp.InputError, match="quaternion"):
        p.plan_joints(Q, goal, box={"size": [0.1, 0.1, 0.1], "pose": [0, 0, 0, 0, 0, 0, 2]})
    with pytest.raises(bomp.InputError, match="limits"):
        p.plan_joints(Q, [0, 0, 0, 0, 0, 99.0])
    with pytest.raises(ValueError, match="sample_period"):
        p.plan_joints(Q, goal, sample_period=0.0)
    # Integer arrays are numbers too.
    r = p.plan_joints(np.array([0, -1, 1, -2, -2, 0], dtype=np.int64), Q)
    assert isinstance(r.status, str)


def test_fk_ik_errors():
    with pytest.raises(ValueError, match="q: expected shape"):
        bomp.fk([0.0] * 5)
    with pytest.raises(bomp.PlanError, match="out of reach"):
        bomp.ik([5.0, 5.0, 5.0, 0, 0, 0, 1])
    with pytest.raises(bomp.InputError, match="unit quaternion"):
        bomp.ik([0.4, 0.1, 0.3, 0, 0, 0, 3])


def test_trajectory_errors(tmp_path, generated, feasible_index, planner):
    doc = planner.plan(generated[feasible_index]).trajectory.to_dict()
    doc["format"] = "nope"
    with pytest.raises(bomp.InputError, match="format is 'nope'"):
        bomp.Trajectory.from_json(doc)
    doc["format"] = "bomp.trajectory.v1"
    doc["q"] = doc["q"][:-1]
    with pytest.raises(bomp.InputError, match="q must have 17 rows"):
        bomp.Trajectory.from_json(doc)
    with pytest.raises(bomp.InputError, match="missing field"):
        bomp.Trajectory.from_json({"format": "bomp.trajectory.v1"})
    with pytest.raises(bomp.InputError, match="t.json"):
        bomp.Trajectory.from_json(tmp_path / "t.json")


def test_sample_errors(generated, feasible_index, planner):
    t = planner.plan(generated[feasible_index]).trajectory
    with pytest.raises(ValueError, match="period"):
        t.sample(0.0)
    with pytest.raises(ValueError, match="period"):
        t.sample(float("nan"))
    with pytest.raises(ValueError, match="what"):
        t.sample(0.01, what="x")
    assert json.loads(t.to_json())["format"] == "bomp.trajectory.v1"
