#!/bin/bash
# Core A: a second fine-tuned DAgger iteration from N = 3 seed 2's first (3000 steps), Table II then Table III.
set -e
OPTS="--out runs/table2s --algorithms maigdt --bc-weight 0.4 --history-weight 1 --no-action-tokens --shipped-sources --safety-filter --workers 1"
fisher reproduce table2 --agents 3 --seeds 2 $OPTS --dagger 2 --dagger-steps 3000 > runs/table2s_n3_seed2_dagger2ft.log 2>&1
fisher reproduce table3 --agents 3 --seeds 2 $OPTS --dagger 2 --dagger-steps 3000 > runs/table3s_n3_seed2_dagger2ft.log 2>&1
