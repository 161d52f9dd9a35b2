#!/bin/bash
# Expert datasets of Table II's recipe (the shipped MADAC sources, 20 episodes from seed 300000,
# randomised layouts), each recorded through the CBF safety filter.
set -e
N=${1:-2}
for S in 1 2 3 4 5; do
  f=runs/cbfdata/expert-cbf_s${S}_n${N}.npz
  [ -f "$f" ] || fisher collect --policy cbf:madac:pretrained --scenario $S --agents $N --episodes 20 --seed 300000 --out "$f" --quiet
done
