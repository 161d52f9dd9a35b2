#!/bin/bash
# Chain A of the session of 2026-12-20 (second): after the N = 4 MADAC sources and expert datasets
# (pid given as $1), the N = 4 SAC+CTDE sources and sub-optimal datasets, then Table II's FISHER at
# N = 4, seed 0 (each resumable: run it again to continue).
cd "$(dirname "$0")/../.." && . .venv/bin/activate && export OMP_NUM_THREADS=1
while kill -0 "$1" 2>/dev/null; do sleep 30; done
fisher reproduce datasets --out runs/table2s --agents 4 --algorithms sac-ctde --bc-weight 0.4 --shipped-sources --quiet
fisher reproduce table2 --out runs/table2s --agents 4 --seeds 0 --algorithms maigdt --bc-weight 0.4 \
    --history-weight 1 --no-action-tokens --shipped-sources --quiet
