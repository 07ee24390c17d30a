#!/usr/bin/env bash
# Issue 19's 40-seed study end to end, resumable across stops (docs/RESULTS.md, "The 40-seed study"):
#   bash analysis/study40.sh train                       # train.py --frameworks all --seeds 40 (resumes runs/NAME)
#   FRESH_SEED=<never used> bash analysis/study40.sh eval  # every model and the zero action on three suites
# NAME (default study-40) names runs/NAME and results/NAME; CONFIG (default configs/long-run.toml:
# the thesis's settings, chunked for a machine that stops) is the run's config file. eval writes
# results/NAME/eval-{suite,paper,fresh} (the suite's with exported actors) and the zero action's
# results/NAME/baselines/scripted-{suite,paper,fresh}; the fresh suite is drawn from FRESH_SEED
# (eval.py --suite-seed), a seed chosen after the models are final.
set -euo pipefail
cd "$(dirname "$0")/.."
name=${NAME:-study-40}
config=${CONFIG:-configs/long-run.toml}
run=runs/$name
results=results/$name
paper=../shared/reference/paper_test_cases.csv
case ${1:-} in
train)
    resume=()
    [[ -f $run/checkpoint.npz ]] && resume=(--resume)
    .venv/bin/python train.py --frameworks all --seeds 40 --config "$config" --out "$run" \
        "${resume[@]}"
    ;;
eval)
    [[ -n ${FRESH_SEED:-} ]] || { echo "set FRESH_SEED to a seed no suite has used" >&2; exit 2; }
    .venv/bin/python eval.py --run "$run" --out "$results/eval-suite" --export --force --no-progress
    .venv/bin/python eval.py --run "$run" --cases "$paper" --out "$results/eval-paper" --force --no-progress
    .venv/bin/python eval.py --run "$run" --suite-seed "$FRESH_SEED" --out "$results/eval-fresh" --force --no-progress
    base=$results/baselines
    .venv/bin/python eval.py --policy scripted --out "$base/scripted-suite" --force --no-progress
    .venv/bin/python eval.py --policy scripted --cases "$paper" --out "$base/scripted-paper" --force --no-progress
    .venv/bin/python eval.py --policy scripted --suite-seed "$FRESH_SEED" --out "$base/scripted-fresh" --force --no-progress
    ;;
*)
    echo "usage: bash analysis/study40.sh train|eval" >&2
    exit 2
    ;;
esac
