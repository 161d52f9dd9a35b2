#!/bin/bash
# DAgger's third iteration at N = 2: the second iteration's model (iter2.sh) drives 20 randomised scenario-4
# layouts (seeds 330000+), each visited state labelled with its own action through the CBF filter; then
# MAIGDT is trained afresh on the five expert datasets and all three iterations' episodes, with the same settings.
# Resume the training: fisher train maigdt --resume runs/dagger/maigdt_dagger3_s4_n2_seed0
set -e
R=runs/dagger/maigdt_dagger2_s4_n2_seed0
F=runs/dagger/fisher-dagger2-cbf-labels_s4_n2_seed0.npz
[ -f $F ] || fisher collect --policy maigdt:$R --label-with cbf:maigdt:$R --scenario 4 --agents 2 --episodes 20 \
  --seed 330000 --out $F --quiet
D=runs/table2s/datasets
fisher train maigdt --dataset $D/expert_s1_n2.npz --dataset $D/expert_s2_n2.npz --dataset $D/expert_s3_n2.npz \
  --dataset $D/expert_s4_n2.npz --dataset $D/expert_s5_n2.npz --dataset runs/dagger/fisher-cbf-labels_s4_n2_seed0.npz --dataset runs/dagger/fisher-dagger1-cbf-labels_s4_n2_seed0.npz \
  --dataset $F --demo runs/table2s/demos/demos_4_n2_apf_10.npz --scenario 4 --agents 2 --seed 0 --steps 20000 \
  --history-weight 1 --no-action-tokens --checkpoint-every 1000 --out runs/dagger/maigdt_dagger3_s4_n2_seed0 --quiet
