#!/bin/bash
# N = 4, seeds 0 and 1: the recipe's chain (three apf-feedback iterations fine-tuned 3000 steps each) with
# the DAgger drivers reading the APF demonstrations of scenarios 1-5 on scenario 4's layouts (4 episodes
# each), as Table III's models read demonstrations of other maps. Table III first (its target), then
# Table II. Written and started 2026-12-25 (thirteenth session) after the N = 3 chain; the N = 4 base
# models are in runs/table2s (kept in results/table2_apffb_n4_seeds01/kept where runs/ did not survive:
# python tools/keep_runs.py restore ...). Run from its own clone:
#   rm -rf /work/jobrepo2; git clone -q /work/main /work/jobrepo2; ln -s /work/main/runs /work/jobrepo2/runs
# Optional first argument: a pid to wait for (the job before this one).
set -e
if [ -n "$1" ]; then while kill -0 "$1" 2>/dev/null; do sleep 30; done; fi
cd /work/jobrepo2
. /work/main/.venv/bin/activate
export PYTHONPATH=/work/jobrepo2 OMP_NUM_THREADS=1
OPTS="--out runs/table2s --algorithms maigdt --bc-weight 0.4 --history-weight 1 --no-action-tokens --shipped-sources --safety-filter --workers 2 --dagger-steps 3000 --dagger-labeller apf-feedback --dagger-demos 1,2,3,4,5"
fisher reproduce table3 --agents 4 --seeds 0,1 $OPTS --dagger 3 >> runs/table3s_n4_seeds01_apffb_dm12345_k3.log 2>&1
fisher reproduce table2 --agents 4 --seeds 0,1 $OPTS --dagger 3 >> runs/table2s_n4_seeds01_apffb_dm12345_k3.log 2>&1
