#!/bin/bash
# Fig. 8 with Table II's MAIGDT recipe (W = 1, no action tokens; not in the paper), N = 2, 3, 4, seed 0, 5000 steps,
# sharing runs/fig8s's sources and datasets (runs named _hw1_noact).
set -e
fisher reproduce fig8 --out runs/fig8s --agents 2,3,4 --seeds 0 --steps 5000 --bc-weight 0.4 --shipped-sources \
  --history-weight 1 --no-action-tokens --workers 1 > runs/fig8s_hw1_noact.log 2>&1
