#!/bin/bash
# Training records for the learned warm start as a Slurm job array: each array task makes its
# shard (the chunks c with c mod K = I, I from SLURM_ARRAY_TASK_ID - SLURM_ARRAY_TASK_MIN,
# K = SLURM_ARRAY_TASK_COUNT), into one shared folder. Resubmitting the same array resumes:
# complete chunks are skipped. About 25,000 stored records (42,000 scenes: ~60 % have a feasible,
# verified pick) on 32 tasks of 1 core each:
#
#   sbatch --array=0-31 docs/cluster/slurm-dataset.sh
#
#SBATCH --job-name=bomp-dataset
#SBATCH --cpus-per-task=1
#SBATCH --mem=1G
#SBATCH --time=02:00:00
#SBATCH --output=bomp-dataset-%A_%a.log
set -euo pipefail
OUT=${BOMP_DATASET_DIR:-$PWD/dataset-s0}
BOMP=${BOMP:-bomp}   # the release binary: cargo build --release && cp target/release/bomp ...
export BOMP_GIT_COMMIT=${BOMP_GIT_COMMIT:-$(git -C "${SLURM_SUBMIT_DIR:-.}" rev-parse HEAD 2>/dev/null || echo unknown)}
"$BOMP" -q dataset generate --count 42000 --seed 0 --out "$OUT" --threads "${SLURM_CPUS_PER_TASK:-1}"
