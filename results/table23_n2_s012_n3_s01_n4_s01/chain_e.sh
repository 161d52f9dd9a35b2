#!/bin/bash
# Core A this session: N = 4 seed 1's table3 after its table2 (running as its own process), then DAgger's first
# iteration again at N = 2, seed 0, now with z from the driver's demonstration (the old runs: runs/archive/table2s_dagger_ownfuture_z).
set -e
OPTS="--out runs/table2s --algorithms maigdt --bc-weight 0.4 --history-weight 1 --no-action-tokens --shipped-sources --safety-filter --workers 1"
while pgrep -f "reproduce table2 --out runs/table2s --agents 4 --seeds 1" >/dev/null; do sleep 30; done
fisher reproduce table3 --agents 4 --seeds 1 $OPTS > runs/table3s_n4_seed1.log 2>&1
fisher reproduce table2 --agents 2 --seeds 0 $OPTS --dagger 1 > runs/table2s_dagger1_n2_seed0.log 2>&1
fisher reproduce table3 --agents 2 --seeds 0 $OPTS --dagger 1 > runs/table3s_dagger1_n2_seed0.log 2>&1
