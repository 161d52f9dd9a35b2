#!/bin/bash
# Next session: put the kept N = 4 runs (seeds 0 and 1: the 20,000-step models and their first,
# second and third apf-feedback DAgger iterations, trained 2026-12-25) back into runs/table2s, then
# (1) Table II at K = 3 (evaluations only) and (2) the chain with its layouts spread over
# scenarios 1-5 (a new chain from the same models), evaluated in Table III, and Table III of chain (1).
# The datasets and the three iterations' episodes are recorded again (about 12 min in all); the kept
# runs are read back by their datasets' content digests, not trained again.
set -e
cd /work/main
. .venv/bin/activate
export OMP_NUM_THREADS=1
python tools/keep_runs.py restore results/table2_apffb_n4_seeds01/kept runs/table2s
OPTS="--out runs/table2s --algorithms maigdt --bc-weight 0.4 --history-weight 1 --no-action-tokens --shipped-sources --safety-filter --workers 2 --dagger-steps 3000 --dagger-labeller apf-feedback"
fisher reproduce table2 --agents 4 --seeds 0,1 $OPTS --dagger 3 >> runs/table2s_n4_seeds01_apffb_k3.log 2>&1
fisher reproduce table3 --agents 4 --seeds 0,1 $OPTS --dagger 3 >> runs/table3s_n4_seeds01_apffb_k3.log 2>&1
fisher reproduce table3 --agents 4 --seeds 0,1 $OPTS --dagger 3 --dagger-scenarios 1,2,3,4,5 >> runs/table3s_n4_seeds01_apffb_on12345_k3.log 2>&1
