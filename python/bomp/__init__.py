"""bomp — bin-optimized motion planning, from Python.

Time-optimal, jerk-limited, collision-free pick motions out of deep bins (the system of
*BOMP: Bin-Optimized Motion Planning*, IROS 2024). This package is a thin layer over the Rust
library: every call below runs the same code as the ``bomp`` command line, so a plan made here
has the same numbers as ``bomp plan``.

>>> import bomp
>>> scene = bomp.scenes.generate(1, seed=7)[0]
>>> result = bomp.Planner().plan(scene)
>>> result.status, result.trajectory.q.shape     # doctest: +SKIP
('solved', (17, 6))

Units are SI (m, rad, s); the world frame is the robot's base frame, z up; quaternions are
``[x, y, z, w]``. Errors: :class:`InputError` (bad input), :class:`PlanError` (no pick, an
unreachable pose), both :class:`BompError`; numpy arguments of the wrong shape or dtype raise
``ValueError`` naming the argument. Planning releases the GIL, so threads plan in parallel.
"""

from ._bomp import (
    BompError,
    InputError,
    PlanError,
    PlanResult,
    Planner,
    Scene,
    Trajectory,
    Workcell,
    __version__,
    fk,
    ik,
    verify,
)
from . import scenes

__all__ = [
    "BompError",
    "InputError",
    "PlanError",
    "PlanResult",
    "Planner",
    "Scene",
    "Trajectory",
    "Workcell",
    "fk",
    "ik",
    "scenes",
    "verify",
    "__version__",
]
