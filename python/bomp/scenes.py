"""Generated bin scenes: the picking cycle of ``bomp scenes generate``."""

from typing import List, Optional

from . import _bomp

__all__ = ["generate"]


def generate(count: int, seed: int, workcell: Optional["_bomp.Workcell"] = None) -> List["_bomp.Scene"]:
    """Generates ``count`` scenes exactly as ``bomp scenes generate --count COUNT --seed SEED``.

    Each scene is a physics-settled bin after a random number of picks, rendered by the
    workcell's overhead camera: ``scene.heightmap`` (30 × 40, m), ``scene.depth`` (m, at the
    millimetre resolution of the written PNG), ``scene.instances``, ``scene.rgb``, the target
    (the highest box no other lies over) and the goal. ``scene.grasp_feasible`` says whether a suction grasp was
    found (scenes without one are returned too, as the command line writes them).
    """
    if count < 0:
        raise ValueError(f"count: {count}; give a number of scenes >= 0")
    if seed < 0:
        raise ValueError(f"seed: {seed}; give a seed >= 0")
    return _bomp.generate_scenes(count, seed, workcell)
