#!/bin/bash
# Session 2026-12-25: runs/ was lost with the checkout; seeds 0 and 1 at N = 4 from scratch
# (datasets from the shipped sources, the 20,000-step models, then apf-feedback DAgger K = 1 and 3).
set -e
cd /work/main
. .venv/bin/activate
export OMP_NUM_THREADS=1
OPTS="--out runs/table2s --algorithms maigdt --bc-weight 0.4 --history-weight 1 --no-action-tokens --shipped-sources --safety-filter --workers 2 --dagger-steps 3000 --dagger-labeller apf-feedback"
for K in 3; do
  fisher reproduce table2 --agents 4 --seeds 0,1 $OPTS --dagger $K >> runs/table2s_n4_seeds01_apffb_k$K.log 2>&1
done
