#!/bin/bash
# Table II's SAC+CTDE rows in runs/table2s (3 settings x 3 seeds at N = 2; their rows are still results/table2_partial's).
set -e
fisher reproduce table2 --out runs/table2s --agents 2 --seeds 0,1,2 --algorithms sac-ctde --bc-weight 0.4 \
  --history-weight 1 --no-action-tokens --shipped-sources --safety-filter --workers 1 > runs/table2s_sac_ctde.log 2>&1
