#!/usr/bin/env bash
# Remakes docs/results/moveit/: generated MoveIt problems for the UR5 and the UR10, planned on
# one thread with and without re-seeding. Run from the repository root after
# `cargo build --release`. Problem sets go to $OUT (default: /tmp/bomp-moveit), records here.
set -euo pipefail
OUT=${OUT:-/tmp/bomp-moveit}
R=docs/results/moveit
B=target/release/bomp
export RAYON_NUM_THREADS=1
for spec in "ur5 1 tune" "ur10 2 tune" "ur5 11 heldout" "ur10 12 heldout"; do
  set -- $spec
  arm=$1 seed=$2 role=$3
  dir=$OUT/${arm}_seed${seed}
  $B moveit generate --urdf robots/assets/$arm/$arm.urdf --count 60 --seed "$seed" --out "$dir" -q
  $B moveit bench --dir "$dir" -q --out $R/${arm}_seed${seed}.jsonl | tee $R/${arm}_seed${seed}.txt
  $B moveit bench --dir "$dir" -q --no-reseed --out $R/${arm}_seed${seed}_noreseed.jsonl | tee $R/${arm}_seed${seed}_noreseed.txt
  $B moveit bench --dir "$dir" -q --no-reseed --bin-settings --out $R/${arm}_seed${seed}_bin.jsonl | tee $R/${arm}_seed${seed}_bin.txt
done
# Time-optimal motions (bisection) on the held-out UR5 set.
$B moveit bench --dir $OUT/ur5_seed11 -q --mode optimal --out $R/ur5_seed11_optimal.jsonl | tee $R/ur5_seed11_optimal.txt
