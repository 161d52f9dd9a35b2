#!/usr/bin/env bash
# MAIGDT (no action tokens, W = 1, 4000 steps, scenario 4, N = 2) on 50 APF episodes with DART
# noise SIGMA (0: plain), scored on the 10 held-out layouts 200000-200009.
#   bash results/table2_diagnosis/dart_maigdt.sh SIGMA    (from the repository root, venv active)
set -euo pipefail
sigma=$1
mkdir -p runs/demos runs/dart
demo=runs/demos/demos_4_n2_apf.npz
[ -f "$demo" ] || fisher demos --scenario 4 --agents 2 --episodes 10 --seed 0 --out runs/demos --quiet
if [ "$sigma" = "0" ]; then
  data=runs/dart/demos_4_n2_apf_plain50.npz
  [ -f "$data" ] || { fisher demos --scenario 4 --agents 2 --episodes 50 --seed 1000 --out runs/dart/plain --quiet &&
                      mv runs/dart/plain/demos_4_n2_apf.npz "$data"; }
else
  data=runs/dart/demos_4_n2_apf_dart$sigma.npz
  [ -f "$data" ] || fisher demos --scenario 4 --agents 2 --episodes 50 --seed 1000 --action-noise "$sigma" \
                      --out runs/dart --quiet
fi
run=runs/dart/maigdt_s4_dart$sigma
if [ -f "$run/checkpoint.safetensors" ]; then
  fisher train maigdt --resume "$run" --quiet
else
  fisher train maigdt --dataset "$data" --demo "$demo" --scenario 4 --agents 2 --steps 4000 --history-weight 1 \
    --no-action-tokens --seed 0 --eval-every 1000 --checkpoint-every 1000 --threads 1 --out "$run" --quiet
fi
python tools/heldout_metrics.py "$run" --demo "$demo" --scenario 4 --agents 2 > "$run/heldout.jsonl"
