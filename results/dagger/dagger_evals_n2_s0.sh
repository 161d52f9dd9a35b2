#!/bin/bash
# Table II and III rows "FISHER + DAgger" of N = 2 seed 0 (its DAgger runs are done), then resume the paused N = 4 job.
O="--out runs/table2s --agents 2 --seeds 0 --algorithms maigdt --bc-weight 0.4 --history-weight 1 --no-action-tokens --shipped-sources --safety-filter --dagger 2 --workers 1 --quiet"
fisher reproduce table2 $O && fisher reproduce table3 $O
pkill -CONT -f "agents 4 --seeds 1"
