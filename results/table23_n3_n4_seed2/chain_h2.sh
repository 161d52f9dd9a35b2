#!/bin/bash
# Core A, after N = 4 seed 2's Tables II and III: one DAgger iteration fine-tuned from that model (3000 steps), Table II.
set -e
OPTS="--out runs/table2s --algorithms maigdt --bc-weight 0.4 --history-weight 1 --no-action-tokens --shipped-sources --safety-filter --workers 1"
fisher reproduce table2 --agents 4 --seeds 2 $OPTS --dagger 1 --dagger-steps 3000 > runs/table2s_n4_seed2_dagger1ft.log 2>&1
