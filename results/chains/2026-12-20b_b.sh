#!/bin/bash
# Chain B of the session of 2026-12-20 (second): after the N = 2 SAC+CTDE sources and sub-optimal datasets
# (pid given as $1), MADAC at N = 4 in scenario 4 on seed 1 (seed 0's source lost the target in every held-out
# episode), then the N = 3 SAC+CTDE sources and datasets (each resumable: run it again to continue).
cd "$(dirname "$0")/../.." && . .venv/bin/activate && export OMP_NUM_THREADS=1
while kill -0 "$1" 2>/dev/null; do sleep 30; done
fisher train madac --scenario 4 --agents 4 --demos runs/table2s/demos/demos_4_n4_apf_10.npz --episodes 120 --seed 1 \
    --threads 1 --bc-weight 0.4 --out runs/madac_bcw_s4_n4_seed1 --quiet || \
    fisher train madac --resume runs/madac_bcw_s4_n4_seed1 --episodes 120 --quiet
fisher reproduce datasets --out runs/table2s --agents 3 --algorithms sac-ctde --bc-weight 0.4 --shipped-sources --quiet
