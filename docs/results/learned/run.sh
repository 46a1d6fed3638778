#!/usr/bin/env bash
# Remakes docs/results/learned/ and the shipped models (assets/models/): the training set
# (seed 1000), the learning-curve models, the shipped models, and the benchmark on the held-out
# scenes (seed 12, never used for training), one thread.
#
#   docs/results/learned/run.sh            # from the repository root, after `cargo build --release`
#
# The dataset took 1 h 50 min on this 2-core machine; on a cluster use docs/cluster/ and point
# DATA at the result. Generated data (DATA, SCENES, the learning-curve models) is not committed.
set -euo pipefail
BOMP=${BOMP:-target/release/bomp}
DATA=${DATA:-data/ds1000}
SCENES=${SCENES:-data/scenes12}
COUNT=${COUNT:-7104}          # global indices attempted (the shipped dataset: 222 chunks of 32)
OUT=docs/results/learned
mkdir -p "$OUT/models" data
$BOMP dataset generate --count "$COUNT" --seed 1000 --out "$DATA"
$BOMP dataset inspect "$DATA" > "$OUT/dataset.txt"
[ -d "$SCENES" ] || $BOMP scenes generate --count 270 --seed 12 --out "$SCENES"
# The shipped models (all records).
$BOMP train --data "$DATA" --out assets/models/bomp.safetensors | tee "$OUT/train_bomp.txt"
$BOMP train --data "$DATA" --out assets/models/bomp-nh.safetensors --no-heightmap | tee "$OUT/train_bomp-nh.txt"
# The learning curve: the first N records (nested subsets).
for n in 1000 2000; do
  $BOMP train --data "$DATA" --records $n --out "$OUT/models/bomp-$n.safetensors" | tee "$OUT/train_bomp-$n.txt"
  cp "$OUT/models/bomp-$n.training.json" "$OUT/"
done
export RAYON_NUM_THREADS=1
$BOMP bench --scenes "$SCENES" --seeds 1 --methods bomp,bomp-nh,bomp-ruckig,bomp-ff,bomp-cold \
  --out "$OUT/bench.jsonl" --report "$OUT/bench.md"
for n in 1000 2000; do
  $BOMP bench --scenes "$SCENES" --seeds 1 --methods bomp --model "$OUT/models/bomp-$n.safetensors" \
    --out "$OUT/bench_bomp-$n.jsonl" --report "$OUT/bench_bomp-$n.md"
done
python3 "$OUT/summary.py" "$OUT"/bench.jsonl > "$OUT/summary.txt"
