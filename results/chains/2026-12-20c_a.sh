#!/bin/bash
# Chain A of the session of 2026-12-20 (third), after Table II's FISHER at N = 4, seed 0 (pid given as $1):
# 1. MADAC (BC term 0.4) on the 50 DART demonstrations of scenario 4, N = 2 (APF with noise 0.3, clean labels),
#    to see whether a source trained on them keeps out of the danger zone; then its metrics on the 10 held-out
#    layouts 200000-200009 (the shipped madac_s4_n2 spent 33.1 s there on average);
# 2. Table III at N = 3 and 4 from runs/table2s's seed-0 models.
# Each step resumes: run the chain again to continue.
cd "$(dirname "$0")/../.." && . .venv/bin/activate && export OMP_NUM_THREADS=1
while kill -0 "$1" 2>/dev/null; do sleep 30; done
run=runs/madac_dart_s4_n2_seed0
if [ -f $run/checkpoint.safetensors ]; then
    fisher train madac --resume $run --quiet
else
    fisher train madac --scenario 4 --agents 2 --demos runs/dart/demos_4_n2_apf_dart0.3.npz --episodes 120 --seed 0 \
        --threads 1 --bc-weight 0.4 --out $run --quiet
fi
if [ ! -f $run/heldout10.jsonl ]; then
    python tools/heldout_metrics.py madac:$run --scenario 4 --agents 2 --episodes 10 > $run/heldout10.jsonl.tmp &&
        mv $run/heldout10.jsonl.tmp $run/heldout10.jsonl
fi
fisher reproduce table3 --out runs/table2s --agents 3,4 --seeds 0 --algorithms maigdt --bc-weight 0.4 \
    --history-weight 1 --no-action-tokens --shipped-sources --quiet
