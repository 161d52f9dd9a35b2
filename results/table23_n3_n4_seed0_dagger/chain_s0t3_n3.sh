#!/bin/bash
# Table III for seed 0 at N = 3 after three fine-tuned DAgger iterations, then one DAgger iteration with the
# corrections drawn 5 times as often on seed 2 (its base model and first relabelled file are reused).
set -e
OPTS="--out runs/table2s --algorithms maigdt --bc-weight 0.4 --history-weight 1 --no-action-tokens --shipped-sources --workers 1"
fisher reproduce table3 --agents 3 --seeds 0 $OPTS --safety-filter --dagger 3 --dagger-steps 3000 >> runs/table3s_n3_seed0_dagger3ft.log 2>&1
cp runs/table2s/table3.md runs/table2s/table3.csv runs/table2s/table3.png runs/t3_n3_seed0_k3/ 2>/dev/null || true
fisher reproduce table2 --agents 3 --seeds 2 $OPTS --dagger 1 --dagger-steps 3000 --dagger-correction-weight 5 >> runs/table2s_n3_seed2_dagger1ftcw5.log 2>&1
