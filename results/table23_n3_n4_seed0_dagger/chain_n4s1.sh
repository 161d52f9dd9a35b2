#!/bin/bash
# N = 4 seed 1: the base model (20,000 steps, checkpoints every 1000), three fine-tuned DAgger iterations, Table II, then Table III.
# Resumable: rerun the same script; finished runs, datasets and evaluations are kept.
set -e
OPTS="--out runs/table2s --algorithms maigdt --bc-weight 0.4 --history-weight 1 --no-action-tokens --shipped-sources --safety-filter --workers 1"
fisher reproduce table2 --agents 4 --seeds 1 $OPTS --dagger 3 --dagger-steps 3000 >> runs/table2s_n4_seed1_dagger3ft.log 2>&1
fisher reproduce table3 --agents 4 --seeds 1 $OPTS --dagger 3 --dagger-steps 3000 >> runs/table3s_n4_seed1_dagger3ft.log 2>&1
