#!/bin/bash
# Core A: DAgger's second iteration with the fix (N = 2, seed 0), then its table3 rows.
set -e
OPTS="--out runs/table2s --algorithms maigdt --bc-weight 0.4 --history-weight 1 --no-action-tokens --shipped-sources --safety-filter --workers 1"
fisher reproduce table2 --agents 2 --seeds 0 $OPTS --dagger 2 > runs/table2s_dagger2_n2_seed0.log 2>&1
fisher reproduce table3 --agents 2 --seeds 0 $OPTS --dagger 2 > runs/table3s_dagger2_n2_seed0.log 2>&1
