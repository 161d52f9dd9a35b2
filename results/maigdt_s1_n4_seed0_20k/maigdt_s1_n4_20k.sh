#!/bin/bash
# A candidate for the shipped N = 4 MAIGDT (scenario 1): the N = 3 recipe that shipped (20,000 steps), here with the
# history term W = 1, on the 20 episodes of the shipped madac_s1_n4 (20/20 full), conditioned on the first APF
# demonstration (seed 0). Resume: fisher train maigdt --resume runs/maigdt_s1_n4_seed0_20k
set -e
fisher train maigdt --dataset runs/fig8s/datasets/expert_s1_n4.npz --demo runs/fig8s/demos/demos_1_n4_apf_10.npz \
  --scenario 1 --agents 4 --steps 20000 --eval-every 1000 --checkpoint-every 1000 --seed 0 --threads 1 \
  --history-weight 1 --out runs/maigdt_s1_n4_seed0_20k --quiet
