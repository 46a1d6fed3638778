"""Plans one generated bin scene and plots the joint trajectories.

    pip install ./python            # once, in a virtualenv (matplotlib optional)
    python python/examples/plan_one.py [--seed 7] [--out plan_one.png]

With matplotlib the picture shows q, v, a and j of every joint over time, sampled at the
controller rate; without it, the Rust library's own plan picture (`bomp plan --plot`).
"""

import argparse

import numpy as np

import bomp


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--out", default="plan_one.png")
    args = ap.parse_args()

    scenes = bomp.scenes.generate(6, seed=args.seed)
    scene = next((s for s in scenes if s.grasp_feasible), None)
    if scene is None:
        raise SystemExit(f"no scene of seed {args.seed} has a feasible grasp; try another seed")
    result = bomp.Planner().plan(scene)
    m = result.metrics
    print(f"status {result.status}, compute {m['compute_s']:.3f} s, warm start {m['warm_start']}")
    if not result.solved:
        raise SystemExit(result.detail or result.status)
    t = result.trajectory
    print(f"duration {t.duration:.3f} s ({t.horizon} x {t.t_step * 1e3:.1f} ms)")
    check = bomp.verify(scene, t)
    print("verified" if check["passed"] else f"verification failed: {check['checks']}")

    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        result.plot(args.out)
        print(f"wrote {args.out} (the library's plot; install matplotlib for the joint plot)")
        return
    period = 0.008
    times = t.sample_times(period)
    fig, axes = plt.subplots(4, 1, sharex=True, figsize=(8, 9))
    for ax, what, unit in zip(axes, "qvaj", ["rad", "rad/s", "rad/s²", "rad/s³"]):
        values = t.sample(period, what=what)
        for i, name in enumerate(t.joint_names):
            ax.plot(times, values[:, i], label=name)
        ax.set_ylabel(f"{what} ({unit})")
        ax.grid(True, alpha=0.3)
    knots = np.arange(t.horizon + 1) * t.t_step
    axes[0].plot(knots, t.q, "k.", markersize=3)
    axes[0].legend(fontsize=7, ncol=3)
    axes[-1].set_xlabel("time (s)")
    fig.suptitle(f"bomp: {t.duration:.3f} s, compute {m['compute_s'] * 1e3:.0f} ms")
    fig.tight_layout()
    fig.savefig(args.out, dpi=100)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
