"""Shared fixtures: the `bomp` command line (to compare with) and a few generated scenes."""

import os
import pathlib
import subprocess

import pytest

import bomp

REPO = pathlib.Path(__file__).resolve().parents[2]
SEED = 7
COUNT = 6


def _cli() -> pathlib.Path:
    env = os.environ.get("BOMP_CLI")
    path = pathlib.Path(env) if env else REPO / "target" / "release" / "bomp"
    if not path.is_file():
        pytest.fail(
            f"the bomp command line is not at {path}: build it with `cargo build --release` "
            "or point BOMP_CLI at it"
        )
    return path


@pytest.fixture(scope="session")
def cli():
    """Runs the `bomp` command line; returns the completed process."""
    path = _cli()

    def run(*args, check=True):
        return subprocess.run(
            [str(path), *map(str, args)], capture_output=True, text=True, check=check
        )

    return run


@pytest.fixture(scope="session")
def scene_dir(cli, tmp_path_factory):
    """`bomp scenes generate --count COUNT --seed SEED`: scene files with their images."""
    out = tmp_path_factory.mktemp("scenes")
    cli("scenes", "generate", "--count", COUNT, "--seed", SEED, "--out", out)
    return out


@pytest.fixture(scope="session")
def generated():
    """The same scenes, generated in Python."""
    return bomp.scenes.generate(COUNT, seed=SEED)


@pytest.fixture(scope="session")
def feasible_index(generated):
    """Index of the first scene with a feasible grasp."""
    for i, s in enumerate(generated):
        if s.grasp_feasible:
            return i
    pytest.fail(f"none of the {COUNT} scenes of seed {SEED} has a feasible grasp")


@pytest.fixture(scope="session")
def planner():
    return bomp.Planner()
