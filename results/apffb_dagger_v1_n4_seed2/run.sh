#!/bin/bash
# One DAgger iteration with the state-feedback APF (through the CBF filter) as the labeller, N = 4: seed 2's
# model without DAgger drives iteration 1's 20 layouts (310000-310019), fine-tuned 3000 steps as the
# CBF-labelled iteration 1 was, evaluated on Table II's five nominal layouts (400000-400004).
set -e
cd /work/main
. .venv/bin/activate
export OMP_NUM_THREADS=1
D=runs/table2s/datasets
BASE=runs/table2s/runs/maigdt_expert_s1+2+3+4+5_on4_n4_seed2_hw1_noact
OUT=runs/apffb_dagger
[ -f $OUT/dagger1apffb_n4_seed2.npz ] || fisher collect --policy maigdt:$BASE --label-with cbf:apf-feedback --scenario 4 --agents 4 \
    --episodes 20 --seed 310000 --out $OUT/dagger1apffb_n4_seed2.npz --quiet
fisher train maigdt $( [ -d $OUT/k1_n4_seed2 ] && echo "--resume $OUT/k1_n4_seed2" || echo "--dataset $D/expert_s1_n4.npz --dataset $D/expert_s2_n4.npz --dataset $D/expert_s3_n4.npz \
    --dataset $D/expert_s4_n4.npz --dataset $D/expert_s5_n4.npz --dataset $OUT/dagger1apffb_n4_seed2.npz \
    --demo runs/table2s/demos/demos_4_n4_apf_10.npz --init $BASE/policy.safetensors --scenario 4 --agents 4 \
    --steps 3000 --seed 2 --eval-every 1000 --checkpoint-every 1000 --threads 1 --out $OUT/k1_n4_seed2" ) --quiet
fisher evaluate --policy maigdt:$OUT/k1_n4_seed2 --scenario 4 --agents 4 --episodes 5 --seed 400000 \
    --out $OUT/k1_n4_seed2_table2_nominal.json
