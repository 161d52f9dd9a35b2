#!/bin/bash
# MAIGDT of Table II's seed-0 recipe at N = $1 (default 2) on its five expert datasets plus one DAgger
# iteration's episodes (collect.sh). Resume: fisher train maigdt --resume runs/dagger/maigdt_dagger1_s4_nN_seed0
set -e
N=${1:-2}
D=runs/table2s/datasets
fisher train maigdt --dataset $D/expert_s1_n$N.npz --dataset $D/expert_s2_n$N.npz --dataset $D/expert_s3_n$N.npz \
  --dataset $D/expert_s4_n$N.npz --dataset $D/expert_s5_n$N.npz --dataset runs/dagger/fisher-cbf-labels_s4_n${N}_seed0.npz \
  --demo runs/table2s/demos/demos_4_n${N}_apf_10.npz --scenario 4 --agents $N --seed 0 --steps 20000 \
  --history-weight 1 --no-action-tokens --out runs/dagger/maigdt_dagger1_s4_n${N}_seed0 --quiet
