#!/bin/bash
# MAIGDT with the filtered-data run's settings on its five filtered datasets plus collect_cbfdata.sh's
# episodes. Resume: fisher train maigdt --resume runs/dagger/maigdt_cbfdata_dagger1_s4_n2_seed0
set -e
D=runs/cbfdata
fisher train maigdt --dataset $D/expert-cbf_s1_n2.npz --dataset $D/expert-cbf_s2_n2.npz --dataset $D/expert-cbf_s3_n2.npz \
  --dataset $D/expert-cbf_s4_n2.npz --dataset $D/expert-cbf_s5_n2.npz \
  --dataset runs/dagger/cbfdata-fisher-cbf-labels_s4_n2_seed0.npz \
  --demo runs/table2s/demos/demos_4_n2_apf_10.npz --scenario 4 --agents 2 --seed 0 --steps 20000 --threads 1 \
  --history-weight 1 --no-action-tokens --eval-every 1000 --checkpoint-every 1000 \
  --out runs/dagger/maigdt_cbfdata_dagger1_s4_n2_seed0 --quiet
