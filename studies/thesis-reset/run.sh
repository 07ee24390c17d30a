#!/usr/bin/env bash
# The thesis-reset study (docs/env.md, "The reset"), run from the repository root:
#   studies/thesis-reset/run.sh baselines    zero action and random policy on the three suites
#   studies/thesis-reset/run.sh tables       the baselines' table (studies/thesis-reset/baselines/)
#   studies/thesis-reset/run.sh close-time   the close's time-out, measured on training draws
#   studies/thesis-reset/run.sh part FRAMEWORK FIRST COUNT
#                                            the study's seeds FIRST..FIRST+COUNT-1 of FRAMEWORK
#                                            (train.py --config configs/study.toml, resumed), then
#                                            collected into studies/thesis-reset/study (committed)
#   studies/thesis-reset/run.sh status       which parts are collected
#   studies/thesis-reset/run.sh pilot        the pilot: seeds 0-3 of each framework (a part each,
#                                            ~35 min here), skipping those collected
#   studies/thesis-reset/run.sh eval-pilot   seeds 0-3 of each collected framework on the three
#                                            suites (eval.py --model-seeds 0-3), merged
# The full study is 7 frameworks x 40 seeds of configs/study.toml trained in parts of 4 seeds (a
# part fits a session here; a seed range trained apart holds the same models to float rounding:
# mjxgrasp.train.parts); the pilot is its first part of each framework. Parts train in
# runs/thesis-40-parts/ (gitignored: checkpoints with replay buffers); what `parts collect` keeps
# (actors packed in float16, gzipped episode logs, TensorBoard scalars, run records) goes to
# studies/thesis-reset/study. Other outputs go to runs/thesis-reset/ (gitignored) unless named.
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

STUDY=$HERE/study
PARTS=runs/thesis-40-parts
FRAMEWORKS=(epsdelta-full binary-full epsdelta-none epsdelta-normal delta-full eps-full epsdelta-binary)

part() {
  local framework=$1 first=$2 count=$3 part resume=()
  [[ $first =~ ^[0-9]+$ && $count =~ ^[0-9]+$ && $count -ge 1 && $((first + count)) -le 40 ]] || {
    echo "part $framework $first $count: FIRST and COUNT must give seeds within 0-39" >&2
    exit 2
  }
  part=$PARTS/$framework
  ((first == 0 && count == 40)) || part=$(printf '%s.seeds-%03d-%03d' "$part" "$first" $((first + count - 1)))
  # a stopped part goes on from its last checkpoint (train.py refuses --resume without one)
  [ -e "$part/checkpoint.npz" ] && resume=(--resume)
  $PY train.py --config configs/study.toml --frameworks "$framework" --first-seed "$first" \
    --seeds "$count" --physics "$PHYSICS" --out "$part" "${resume[@]}"
  $PY -m mjxgrasp.train.parts collect "$part" "$STUDY"
}

# the frameworks whose seeds 0-3 are collected
pilot_collected() {
  $PY - "$STUDY" <<'PYEOF'
import sys
from mjxgrasp.train import parts
held = parts.collected_seeds(sys.argv[1]) if __import__("os").path.isdir(sys.argv[1]) else {}
print(" ".join(f for f, seeds in held.items() if set(range(4)) <= set(seeds)))
PYEOF
}

pilot() {
  local done framework
  done=" $(pilot_collected) "
  for framework in "${FRAMEWORKS[@]}"; do
    [[ $done == *" $framework "* ]] && continue
    part "$framework" 0 4
  done
}

eval_pilot() {
  local suite framework out parts_done=()
  for suite in suite paper fresh; do
    parts_done=()
    for framework in $(pilot_collected); do
      out=$OUT/pilot-parts/$suite/$framework
      if [ ! -f "$out/summary.json" ]; then
        # shellcheck disable=SC2046
        $PY eval.py --actors "$STUDY/actors" --frameworks "$framework" --model-seeds 0-3 \
          $(suite_args $suite) --physics "$PHYSICS" --no-plots --no-progress --force --out "$out"
      fi
      parts_done+=("$out")
    done
    $PY -m mjxgrasp.evaluate.merge "$HERE/pilot/eval-$suite" "${parts_done[@]}" --force --no-plots
    xz -9e -f "$HERE/pilot/eval-$suite/cases.csv"
  done
  $PY -m mjxgrasp.train.parts curves "$STUDY" "$HERE/pilot/training_curves.png"
  $PY $HERE/pilot.py --pilot "$HERE/pilot" --baselines "$HERE/baselines" --report "$HERE/README.md"
}

case "${1:-}" in
  baselines) baselines ;;
  tables) tables ;;
  close-time) $PY $HERE/close_time.py --envs 300 --seed 1 ;;
  part) [ $# -eq 4 ] || { echo "usage: $0 part FRAMEWORK FIRST COUNT" >&2; exit 2; }; part "$2" "$3" "$4" ;;
  status) $PY -m mjxgrasp.train.parts status "$STUDY" ;;
  pilot) pilot ;;
  eval-pilot) eval_pilot ;;
  *) echo "usage: $0 baselines|tables|close-time|part FRAMEWORK FIRST COUNT|status|pilot|eval-pilot" >&2; exit 2 ;;
esac
