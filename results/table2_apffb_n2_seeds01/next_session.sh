#!/bin/bash
# N = 2, seeds 0 and 1, with the N = 4 recipe (20,000-step models, then three apf-feedback DAgger
# iterations fine-tuned 3000 steps each), then its Table III. Written 2026-12-25 (thirteenth session),
# started there after the N = 3 chain; where runs/table2s survives the same command resumes every run
# from its checkpoints (1000 steps), where it does not it records the datasets again and starts afresh.
# Run from a clone, so that edits in /work/main cannot break the jobs mid-run:
#   rm -rf /work/jobrepo; git clone -q /work/main /work/jobrepo; ln -s /work/main/runs /work/jobrepo/runs
# Optional first argument: a pid to wait for (the job before this one).
set -e
if [ -n "$1" ]; then while kill -0 "$1" 2>/dev/null; do sleep 30; done; fi
cd /work/jobrepo
. /work/main/.venv/bin/activate
export PYTHONPATH=/work/jobrepo OMP_NUM_THREADS=1
mkdir -p runs
OPTS="--out runs/table2s --algorithms maigdt --bc-weight 0.4 --history-weight 1 --no-action-tokens --shipped-sources --safety-filter --workers 2 --dagger-steps 3000 --dagger-labeller apf-feedback"
fisher reproduce table2 --agents 2 --seeds 0,1 $OPTS --dagger 3 >> runs/table2s_n2_seeds01_apffb_k3.log 2>&1
fisher reproduce table3 --agents 2 --seeds 0,1 $OPTS --dagger 3 >> runs/table3s_n2_seeds01_apffb_k3.log 2>&1
# Keep them before the stop (5.5 MB a run):
#   python tools/keep_runs.py keep --without-evaluations runs/table2s results/table2_apffb_n2_seeds01/kept RUN...
