#!/bin/bash
# Core B: N = 3's third training seed, Table II then III.
set -e
OPTS="--out runs/table2s --algorithms maigdt --bc-weight 0.4 --history-weight 1 --no-action-tokens --shipped-sources --safety-filter --workers 1"
fisher reproduce table2 --agents 3 --seeds 2 $OPTS > runs/table2s_n3_seed2.log 2>&1
fisher reproduce table3 --agents 3 --seeds 2 $OPTS > runs/table3s_n3_seed2.log 2>&1
