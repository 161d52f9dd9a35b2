#!/bin/bash
# Core B, after N = 3 seed 2's Table II (pid given): one DAgger iteration fine-tuned from that model
# (3000 steps), Table II then Table III (both with the model without DAgger and the DAgger rows).
set -e
while kill -0 "$1" 2>/dev/null; do sleep 20; done
OPTS="--out runs/table2s --algorithms maigdt --bc-weight 0.4 --history-weight 1 --no-action-tokens --shipped-sources --safety-filter --workers 1"
fisher reproduce table2 --agents 3 --seeds 2 $OPTS --dagger 1 --dagger-steps 3000 > runs/table2s_n3_seed2_dagger1ft.log 2>&1
fisher reproduce table3 --agents 3 --seeds 2 $OPTS --dagger 1 --dagger-steps 3000 > runs/table3s_n3_seed2_dagger1ft.log 2>&1
