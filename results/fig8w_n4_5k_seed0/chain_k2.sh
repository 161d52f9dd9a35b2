#!/bin/bash
# After chain_l (pid given): Fig. 8 at N = 4 with Table II's MAIGDT recipe (W = 1, no action tokens), seed 0, 5000 steps.
set -e
while kill -0 "$1" 2>/dev/null; do sleep 20; done
fisher reproduce fig8 --out runs/fig8w --agents 4 --seeds 0 --steps 5000 --bc-weight 0.4 --history-weight 1 --no-action-tokens --shipped-sources --workers 2 > runs/fig8w_n4.log 2>&1
