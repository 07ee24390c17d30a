#!/usr/bin/env bash
# The thesis-reset study (docs/env.md, "The reset"), run from the repository root:
#   studies/thesis-reset/run.sh baselines    zero action and random policy on the three suites
#   studies/thesis-reset/run.sh tables       the baselines' table (studies/thesis-reset/baselines/)
#   studies/thesis-reset/run.sh close-time   the close's time-out, measured on training draws
#   studies/thesis-reset/run.sh pilot        7 frameworks x 4 seeds x 25,000 steps (~1.3 h here)
#   studies/thesis-reset/run.sh eval-pilot   the pilot's models on the three suites
# Outputs go to runs/thesis-reset/ (gitignored); only tables and compact summaries are committed.
set -euo pipefail
cd "$(dirname "$0")/../.."
PY=${PY:-python}
export PYTHONPATH=.${PYTHONPATH:+:$PYTHONPATH}
OUT=runs/thesis-reset
PAPER=../shared/reference/paper_test_cases.csv
FRESH_SEED=1985471
PHYSICS=${PHYSICS:-auto}
HERE=studies/thesis-reset

# suite name -> eval.py arguments
suite_args() {
  case "$1" in
    suite) echo "--cases mjxgrasp/data/test_suite.csv" ;;
    paper) echo "--cases $PAPER" ;;
    fresh) echo "--suite-seed $FRESH_SEED" ;;
  esac
}

baselines() {
  for suite in suite paper fresh; do
    # shellcheck disable=SC2046
    $PY eval.py --policy scripted $(suite_args $suite) --physics "$PHYSICS" --no-plots \
      --no-progress --force --out "$OUT/baselines/scripted-$suite"
    # shellcheck disable=SC2046
    $PY eval.py --policy random --seeds 4 $(suite_args $suite) --physics "$PHYSICS" --no-plots \
      --no-progress --force --out "$OUT/baselines/random-$suite"
    if [ "$suite" = fresh ]; then
      $PY $HERE/limits.py --suite-seed $FRESH_SEED --out "$OUT/baselines/limits-$suite.json"
    else
      # shellcheck disable=SC2046
      $PY $HERE/limits.py $(suite_args $suite) --out "$OUT/baselines/limits-$suite.json"
    fi
  done
  tables
}

tables() {
  $PY $HERE/tables.py --runs "$OUT/baselines" --out $HERE/baselines
}

pilot() {
  # a stopped pilot goes on from its last checkpoint (train.py refuses --resume without one)
  local resume=()
  [ -e "$OUT/pilot/checkpoint.npz" ] && resume=(--resume)
  $PY train.py --preset cpu-study --physics "$PHYSICS" --out "$OUT/pilot" "${resume[@]}"
}

eval_pilot() {
  for suite in suite paper fresh; do
    # shellcheck disable=SC2046
    $PY eval.py --run "$OUT/pilot" $(suite_args $suite) --physics "$PHYSICS" --force \
      --out "$OUT/pilot/eval-$suite"
  done
}

case "${1:-}" in
  baselines) baselines ;;
  tables) tables ;;
  close-time) $PY $HERE/close_time.py --envs 300 --seed 1 ;;
  pilot) pilot ;;
  eval-pilot) eval_pilot ;;
  *) echo "usage: $0 baselines|tables|close-time|pilot|eval-pilot" >&2; exit 2 ;;
esac
