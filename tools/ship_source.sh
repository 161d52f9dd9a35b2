#!/bin/bash
# Ship a stage-2 source run's policy: tools/ship_source.sh RUN ALGORITHM SCENARIO N [RESULTS_DIR]
# copies RUN/policy.safetensors to fisher/learn/pretrained/ALGORITHM_sSCENARIO_nN.safetensors, RUN's
# log.csv, config.json and curve.png to RESULTS_DIR, and scores the file on the 20 held-out layouts
# (seeds 200000-200019) into RESULTS_DIR/heldout_final.json. Run with the venv active.
set -euo pipefail
run=$1 algorithm=$2 scenario=$3 n=$4
results=${5:-results/${algorithm//-/}_s${scenario}_n${n}_seed0}
file=fisher/learn/pretrained/${algorithm}_s${scenario}_n${n}.safetensors
[ -f "$run/policy.safetensors" ] || { echo "$run: no policy.safetensors" >&2; exit 2; }
mkdir -p "$results"
cp "$run/log.csv" "$run/config.json" "$run/curve.png" "$results/"
cp "$run/policy.safetensors" "$file.tmp" && mv "$file.tmp" "$file"
OMP_NUM_THREADS=1 fisher evaluate --policy "$file" --scenario "$scenario" --agents "$n" --episodes 20 \
    --out "$results/heldout_final.json" | tail -1
