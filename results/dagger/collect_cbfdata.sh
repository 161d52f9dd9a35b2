#!/bin/bash
# DAgger on the filtered-data FISHER (N = 2, trained on the five expert datasets recorded through the CBF
# filter): the model alone drives 40 randomised scenario-4 layouts (seeds 310000+), each visited state
# labelled with its own action passed through the filter. Every action in its training data is then a
# filtered one.
set -e
R=runs/maigdt_cbfdata_s4_n2_seed0
fisher collect --policy maigdt:$R --label-with cbf:maigdt:$R --scenario 4 --agents 2 --episodes 40 --seed 310000 \
  --out runs/dagger/cbfdata-fisher-cbf-labels_s4_n2_seed0.npz --quiet
