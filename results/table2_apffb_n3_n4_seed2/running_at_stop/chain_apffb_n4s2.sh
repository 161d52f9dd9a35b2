#!/bin/bash
# N = 4 seed 2: DAgger with apf-feedback labels (the APF's field on each visited state, through the CBF
# filter), fine-tuned 3000 steps per iteration from seed 2's model; Table II after iterations 1, 2 and 3.
set -e
cd /work/main
. .venv/bin/activate
export OMP_NUM_THREADS=1
OPTS="--out runs/table2s --algorithms maigdt --bc-weight 0.4 --history-weight 1 --no-action-tokens --shipped-sources --safety-filter --workers 1"
for K in 1 2 3; do
  fisher reproduce table2 --agents ${N:-4} --seeds 2 $OPTS --dagger $K --dagger-steps 3000 --dagger-labeller apf-feedback >> runs/table2s_n${N:-4}_seed2_apffb_k$K.log 2>&1
  cp runs/table2s/table2.md runs/table2s_n${N:-4}_seed2_apffb_k$K.md
done
