#!/bin/bash
# Next session (written 2026-12-25, twelfth session): N = 3, seeds 0 and 1, with the N = 4 recipe
# (20,000-step models, then three apf-feedback DAgger iterations fine-tuned 3000 steps each), then
# its Table III. Started at the end of the twelfth session from runs/session12d.sh: where runs/table2s
# survived, the same command resumes the base models from their 1000-step checkpoints; where it did
# not, it records the datasets again (about 1 min) and trains from the start (about 86 min for the
# two side by side, then about 15 min an iteration, then about 10 min of Table II evaluations).
# The N = 4 runs need not be restored for this (the N = 3 runs share only the folder).
# Run the jobs from a clone, so that edits in /work/main cannot break them mid-run:
#   git clone -q /work/main /work/jobrepo && ln -s /work/main/runs /work/jobrepo/runs
set -e
cd /work/jobrepo
. /work/main/.venv/bin/activate
export PYTHONPATH=/work/jobrepo OMP_NUM_THREADS=1
mkdir -p runs
OPTS="--out runs/table2s --algorithms maigdt --bc-weight 0.4 --history-weight 1 --no-action-tokens --shipped-sources --safety-filter --workers 2 --dagger-steps 3000 --dagger-labeller apf-feedback"
fisher reproduce table2 --agents 3 --seeds 0,1 $OPTS --dagger 3 >> runs/table2s_n3_seeds01_apffb_k3.log 2>&1
fisher reproduce table3 --agents 3 --seeds 0,1 $OPTS --dagger 3 >> runs/table3s_n3_seeds01_apffb_k3.log 2>&1
# Keep them before the stop (5.5 MB a run):
#   python tools/keep_runs.py keep --without-evaluations runs/table2s results/table2_apffb_n3_seeds01/kept RUN...
