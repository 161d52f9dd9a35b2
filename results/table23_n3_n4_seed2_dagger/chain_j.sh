#!/bin/bash
# Core B: the same at N = 4 seed 2, Table II then Table III (Table III also gets the first iteration's rows).
set -e
OPTS="--out runs/table2s --algorithms maigdt --bc-weight 0.4 --history-weight 1 --no-action-tokens --shipped-sources --safety-filter --workers 1"
fisher reproduce table2 --agents 4 --seeds 2 $OPTS --dagger 2 --dagger-steps 3000 > runs/table2s_n4_seed2_dagger2ft.log 2>&1
fisher reproduce table3 --agents 4 --seeds 2 $OPTS --dagger 2 --dagger-steps 3000 > runs/table3s_n4_seed2_dagger2ft.log 2>&1
