#!/bin/bash
# One DAgger iteration's data for Table II's seed-0 FISHER at N = $1 (default 2): the policy alone drives
# in scenario 4 (randomised layouts, seeds 310000+, apart from the datasets' 300000+ and Table II's
# 400000+), and each visited state is labelled with the same policy's action passed through the
# CBF filter (so the label differs from the applied action only where a barrier would fail).
set -e
N=${1:-2}
R=runs/table2s/runs/maigdt_expert_s1+2+3+4+5_on4_n${N}_seed0_hw1_noact
fisher collect --policy maigdt:$R --label-with cbf:maigdt:$R --scenario 4 --agents $N --episodes 20 --seed 310000 \
  --out runs/dagger/fisher-cbf-labels_s4_n${N}_seed0.npz --quiet
