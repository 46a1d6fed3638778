"""What the Python binding adds per plan call: 100 plans of one fixed scene.

    python python/benches/overhead.py [--plans 100] [--seed 7]

Prints, per call: the Python wall time; the Rust side's own wall time of the same call
(`PlanResult.elapsed_s`: pick set-up, plan, trajectory file); and their difference, the cost of
crossing into Rust and back (argument conversion, releasing and taking the GIL, building the
result objects). Compare the wall time with `cargo bench --bench plan -- scene_planner`, which
plans the same scene (seed 7, the first with a feasible grasp) through the same
`ScenePlanner::plan_scene` without Python. Run it on an otherwise idle machine, one thread
(`RAYON_NUM_THREADS=1`).
"""

import argparse
import statistics
import time

import bomp


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--plans", type=int, default=100)
    ap.add_argument("--seed", type=int, default=7)
    args = ap.parse_args()
    scene = next(s for s in bomp.scenes.generate(6, seed=args.seed) if s.grasp_feasible)
    planner = bomp.Planner()
    planner.plan(scene)  # warm-up
    wall, rust = [], []
    for _ in range(args.plans):
        t0 = time.perf_counter()
        r = planner.plan(scene)
        wall.append(time.perf_counter() - t0)
        rust.append(r.elapsed_s)
    over = [w - r for w, r in zip(wall, rust)]
    ms = lambda xs: f"median {statistics.median(xs) * 1e3:8.3f} ms, mean {statistics.fmean(xs) * 1e3:8.3f} ms"
    print(f"{args.plans} plans of seed {args.seed}'s first feasible scene ({r.status})")
    print(f"python wall time     {ms(wall)}")
    print(f"rust side            {ms(rust)}")
    print(f"binding overhead     {ms(over)}")


if __name__ == "__main__":
    main()
