#!/usr/bin/env bash
# Train and evaluate attempts at the learning gap, one after another (docs/RESULTS.md, "Attempts"):
#   bash analysis/attempts.sh tau holding ...    # configs/fix-NAME.toml for each NAME
# Each: epsdelta-full x 4 seeds x 25,000 steps (runs/fix-NAME, resumable), then eval.py on the
# project's suite with exported actors (results/attempts/fix-NAME). FRAMEWORKS and SEEDS override
# the models; SUFFIX names a second run of one attempt (runs/fix-NAME-SUFFIX, results likewise).
set -euo pipefail
cd "$(dirname "$0")/.."
frameworks=${FRAMEWORKS:-epsdelta-full}
seeds=${SEEDS:-4}
for name in "$@"; do
    config=configs/fix-$name.toml
    [[ -f $config ]] || { echo "no such attempt: $config" >&2; exit 2; }
    out=fix-$name${SUFFIX:+-$SUFFIX}
    run=runs/$out
    resume=()
    [[ -f $run/checkpoint.npz ]] && resume=(--resume)
    .venv/bin/python train.py --preset cpu-study --frameworks "$frameworks" --seeds "$seeds" \
        --config "$config" --out "$run" --no-progress "${resume[@]}"
    .venv/bin/python eval.py --run "$run" --out "results/attempts/$out" --export --force
done
