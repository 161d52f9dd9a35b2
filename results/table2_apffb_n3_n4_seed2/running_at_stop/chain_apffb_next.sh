#!/bin/bash
# Next session: apf-feedback DAgger for seeds 0 and 1 (their models without DAgger exist), N from the
# environment (N=3 or N=4), K = 1..3 of Table II, then Table III at K = 1 and at K = 3 for seeds 0-2.
# Resumable: rerun; finished datasets, runs and evaluations are kept.
set -e
cd /work/main
. .venv/bin/activate
export OMP_NUM_THREADS=1
OPTS="--out runs/table2s --algorithms maigdt --bc-weight 0.4 --history-weight 1 --no-action-tokens --shipped-sources --safety-filter --workers 1 --dagger-steps 3000 --dagger-labeller apf-feedback"
for S in 0 1; do
  for K in 1 2 3; do
    fisher reproduce table2 --agents $N --seeds $S $OPTS --dagger $K >> runs/table2s_n${N}_seed${S}_apffb_k$K.log 2>&1
  done
done
for K in 3; do
  fisher reproduce table3 --agents $N --seeds 0,1,2 $OPTS --dagger $K >> runs/table3s_n${N}_apffb_k$K.log 2>&1
done
