#!/usr/bin/env bash
# The thesis-reset study (docs/env.md, "The reset"), run from the repository root:
#   studies/thesis-reset/run.sh baselines [SUITE ...]
#                                            zero action and random policy on the three suites
#                                            (or those named: suite, paper, fresh, unseen-SEED)
#   studies/thesis-reset/run.sh tables       the baselines' table (studies/thesis-reset/baselines/)
#   studies/thesis-reset/run.sh close-time   the close's time-out, measured on training draws
#   studies/thesis-reset/run.sh part FRAMEWORK FIRST COUNT
#                                            the study's seeds FIRST..FIRST+COUNT-1 of FRAMEWORK
#                                            (train.py --config configs/study.toml, resumed), then
#                                            collected into studies/thesis-reset/study (committed),
#                                            then evaluated (eval-part)
#   studies/thesis-reset/run.sh round FIRST COUNT [FRAMEWORK ...]
#                                            seeds FIRST..FIRST+COUNT-1 of the frameworks (all 7
#                                            by default) not yet collected, in one run (cheaper
#                                            per model than a part each), collected as a part per
#                                            framework, then each evaluated (eval-part);
#                                            round-train: without the evaluations
#   studies/thesis-reset/run.sh train-round|collect-round FIRST COUNT FRAMEWORK ...
#                                            round-train's two halves, for chain.sh's jobs: train
#                                            those frameworks in one run (resumed), collect it
#   studies/thesis-reset/run.sh eval-part FRAMEWORK FIRST COUNT [SUITE ...]
#                                            a collected part on suites (suite paper fresh by
#                                            default; unseen-SEED: the suite drawn from SEED) into
#                                            studies/thesis-reset/study/eval-parts/SUITE/PART
#   studies/thesis-reset/run.sh status       which parts are collected
#   studies/thesis-reset/run.sh parts        the collected 4-seed parts, "FRAMEWORK FIRST" lines
#   studies/thesis-reset/run.sh collected|evaluated FRAMEWORK FIRST COUNT
#                                            exit 0 where that part is collected / evaluated
#   [UNSEEN_SEED=S] studies/thesis-reset/run.sh eval
#                                            the complete study: every part on the known suites
#                                            (eval-part), merged into studies/thesis-reset/eval-SUITE;
#                                            with UNSEEN_SEED (drawn once the models are final)
#                                            that suite and its baselines too (eval-unseen)
#                                            (PARTIAL=1: the parts collected so far, merged into
#                                            runs/thesis-reset/partial/)
#   [PARTIAL=1] studies/thesis-reset/run.sh report
#                                            the README's generated blocks and analysis/, from
#                                            the merged evaluations (PARTIAL=1: those of the
#                                            parts so far, into runs/thesis-reset/partial/)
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
  local suite args suites=("$@")
  ((${#suites[@]})) || suites=(suite paper fresh)
  for suite in "${suites[@]}"; do
    case $suite in
      unseen-*) args="--suite-seed ${suite#unseen-}" ;;
      *) args=$(suite_args "$suite") ;;
    esac
    # shellcheck disable=SC2086
    $PY eval.py --policy scripted $args --physics "$PHYSICS" --no-plots \
      --no-progress --force --out "$OUT/baselines/scripted-${suite%%-*}"
    # shellcheck disable=SC2086
    $PY eval.py --policy random --seeds 4 $args --physics "$PHYSICS" --no-plots \
      --no-progress --force --out "$OUT/baselines/random-${suite%%-*}"
    # shellcheck disable=SC2086
    $PY $HERE/limits.py $args --out "$OUT/baselines/limits-${suite%%-*}.json"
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
  check_range "$first" "$count"
  part=$PARTS/$(part_name "$framework" "$first" "$count")
  # a stopped part goes on from its last checkpoint (train.py refuses --resume without one)
  [ -e "$part/checkpoint.npz" ] && resume=(--resume)
  $PY train.py --config configs/study.toml --frameworks "$framework" --first-seed "$first" \
    --seeds "$count" --physics "$PHYSICS" --out "$part" "${resume[@]}"
  $PY -m mjxgrasp.train.parts collect "$part" "$STUDY"
  eval_part "$framework" "$first" "$count"
}

# whether FRAMEWORK's seeds FIRST..FIRST+COUNT-1 are all collected
is_collected() {
  $PY - "$STUDY" "$@" <<'PYEOF'
import os, sys
from mjxgrasp.train import parts
study, framework, first, count = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
held = parts.collected_seeds(study).get(framework, []) if os.path.isdir(study) else []
sys.exit(0 if set(range(first, first + count)) <= set(held) else 1)
PYEOF
}

# whether FRAMEWORK's part FIRST COUNT is evaluated on each SUITE (default: the known three)
is_evaluated() {
  local out suite suites=("${@:4}")
  ((${#suites[@]})) || suites=(suite paper fresh)
  for suite in "${suites[@]}"; do
    out=$STUDY/eval-parts/$suite/$(part_name "$1" "$2" "$3")
    [[ -f $out/summary.json && -f $out/cases.csv.xz ]] || return 1
  done
}

# seeds FIRST..FIRST+COUNT-1 of several frameworks (default: the 7), those not yet collected,
# in one run: one process trains them vmapped together, less time per model than a part each;
# then collected into $STUDY as a part per framework (the same names as `part`'s)
round_train() {
  local first=$1 count=$2 frameworks=("${@:3}") todo=() framework
  check_range "$first" "$count"
  ((${#frameworks[@]})) || frameworks=("${FRAMEWORKS[@]}")
  for framework in "${frameworks[@]}"; do
    is_collected "$framework" "$first" "$count" || todo+=("$framework")
  done
  ((${#todo[@]})) || return 0
  train_round "$first" "$count" "${todo[@]}"
  collect_round "$first" "$count" "${todo[@]}"
}

check_range() {
  [[ $1 =~ ^[0-9]+$ && $2 =~ ^[0-9]+$ && $2 -ge 1 && $(($1 + $2)) -le 40 ]] || {
    echo "FIRST $1 and COUNT $2 must give seeds within 0-39" >&2
    exit 2
  }
}

# the run folder of a round of these frameworks: FW1+FW2+....seeds-SSS-EEE
round_dir() {
  local first=$1 count=$2
  echo "$PARTS/$(IFS=+; echo "${*:3}").$(printf 'seeds-%03d-%03d' "$first" $((first + count - 1)))"
}

# train seeds FIRST..FIRST+COUNT-1 of the frameworks in one run (resumed if it has a checkpoint)
train_round() {
  local first=$1 count=$2 run resume=()
  check_range "$first" "$count"
  (($# > 2)) || { echo "train-round: name the frameworks" >&2; exit 2; }
  run=$(round_dir "$@")
  [ -e "$run/checkpoint.npz" ] && resume=(--resume)
  $PY train.py --config configs/study.toml --frameworks "$(IFS=,; echo "${*:3}")" \
    --first-seed "$first" --seeds "$count" --physics "$PHYSICS" --out "$run" "${resume[@]}"
}

# collect a trained round into $STUDY as a part per framework
collect_round() {
  check_range "$1" "$2"
  (($# > 2)) || { echo "collect-round: name the frameworks" >&2; exit 2; }
  $PY -m mjxgrasp.train.parts collect "$(round_dir "$@")" "$STUDY"
}

round() {
  local first=$1 count=$2 framework frameworks=("${@:3}")
  round_train "$@"
  ((${#frameworks[@]})) || frameworks=("${FRAMEWORKS[@]}")
  for framework in "${frameworks[@]}"; do
    eval_part "$framework" "$first" "$count"
  done
}

# a part's folder name: FRAMEWORK.seeds-SSS-EEE (the whole 40 seeds: FRAMEWORK)
part_name() {
  local framework=$1 first=$2 count=$3
  if ((first == 0 && count == 40)); then echo "$framework"; else
    printf '%s.seeds-%03d-%03d' "$framework" "$first" $((first + count - 1))
  fi
}

# a collected part's models on suites (default: the three known ones; unseen-SEED: the suite
# drawn from SEED), each into $STUDY/eval-parts/SUITE/PART unless there already
eval_part() {
  local framework=$1 first=$2 count=$3 suite out args suites=("${@:4}")
  ((${#suites[@]})) || suites=(suite paper fresh)
  for suite in "${suites[@]}"; do
    out=$STUDY/eval-parts/$suite/$(part_name "$framework" "$first" "$count")
    is_evaluated "$framework" "$first" "$count" "$suite" && continue
    case $suite in
      unseen-*) args="--suite-seed ${suite#unseen-}" ;;
      *) args=$(suite_args "$suite") ;;
    esac
    # shellcheck disable=SC2086
    $PY eval.py --actors "$STUDY/actors" --frameworks "$framework" \
      --model-seeds "$first-$((first + count - 1))" $args --physics "$PHYSICS" --no-plots \
      --no-progress --force --out "$out"
    rm -f "$out/summary.md" "$out/mujoco.log"
    xz -9e -f "$out/cases.csv"
    # a drawn suite's cases are kept once, beside its parts (the same for every part)
    if [[ -f $out/suite.csv ]]; then
      if [[ -f $STUDY/eval-parts/$suite/suite.csv ]]; then
        cmp -s "$out/suite.csv" "$STUDY/eval-parts/$suite/suite.csv" || {
          echo "$out drew other cases than $STUDY/eval-parts/$suite/suite.csv" >&2
          exit 1
        }
        rm "$out/suite.csv"
      else
        mv "$out/suite.csv" "$STUDY/eval-parts/$suite/suite.csv"
      fi
    fi
  done
}

# the collected 4-seed parts, as "FRAMEWORK FIRST" lines
collected_parts() {
  $PY - "$STUDY" <<'PYEOF'
import sys
from mjxgrasp.train import parts
for framework, seeds in parts.collected_seeds(sys.argv[1]).items():
    for first in sorted(s for s in seeds if s % 4 == 0 and set(range(s, s + 4)) <= set(seeds)):
        print(framework, first)
PYEOF
}

# every part of the complete study on the known suites, merged into $HERE/eval-SUITE; with
# UNSEEN_SEED (a seed drawn once every model is final, before anything else is looked at on
# it) that suite too, into $HERE/eval-unseen; then the baselines on every suite. PARTIAL=1
# merges the parts collected so far into runs/thesis-reset/partial/ instead (no unseen suite).
evaluate() {
  local suite framework first folders unseen=() done into=$HERE
  if [[ ${PARTIAL:-} == 1 ]]; then
    [[ -z ${UNSEEN_SEED:-} ]] || { echo "eval: the unseen suite waits for every part" >&2; exit 2; }
    into=$OUT/partial
  else
    $PY -m mjxgrasp.train.parts status "$STUDY" --complete >/dev/null || {
      echo "eval: collect every part first (run.sh status), or PARTIAL=1" >&2
      exit 2
    }
  fi
  if [[ -n ${UNSEEN_SEED:-} ]]; then
    for done in "$STUDY"/eval-parts/unseen-*; do
      [[ -e $done && ${done##*/} != "unseen-$UNSEEN_SEED" ]] && {
        echo "$done holds another unseen suite: go on with UNSEEN_SEED=${done##*/unseen-}" >&2
        exit 2
      }
    done
    unseen=("unseen-$UNSEEN_SEED")
  fi
  for suite in suite paper fresh "${unseen[@]}"; do
    folders=()
    # the parts' list on fd 3, so that no evaluation can read it from stdin
    while read -r -u 3 framework first; do
      eval_part "$framework" "$first" 4 "$suite"
      folders+=("$STUDY/eval-parts/$suite/$(part_name "$framework" "$first" 4)")
    done 3< <(collected_parts)
    $PY -m mjxgrasp.evaluate.merge "$into/eval-${suite%%-*}" "${folders[@]}" --force
    xz -9e -f "$into/eval-${suite%%-*}/cases.csv"
    if [[ -f $STUDY/eval-parts/$suite/suite.csv ]]; then
      cp "$STUDY/eval-parts/$suite/suite.csv" "$into/eval-${suite%%-*}/suite.csv"
    fi
  done
  $PY -m mjxgrasp.train.parts curves "$STUDY" "$into/eval-suite/training_curves.png"
  [[ $into == "$HERE" ]] && baselines suite paper fresh "${unseen[@]}"
  return 0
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
  $PY $HERE/report.py --evals "$HERE/pilot" --seeds 0-3 --baselines "$HERE/baselines" \
    --report "$HERE/README.md" --block pilot
}

# the report's generated blocks in README.md, from the merged evaluations: the summary and the
# 40-seed tables (analysis.tables), the held force and issue 34's goals (report.py --goals-only),
# the pilot (report.py --seeds 0-3); then the analyses, into $HERE/analysis/ (each file's first
# line its command): seed_subsets, versus_scripted, shared_losses (whether the frameworks lose
# the same cases), episode_ends (where the lost trials end, and the cases no policy can hold)
# and held_grip (where the held force comes from: links, finger servos at their limit, wrist).
# PARTIAL=1: from runs/thesis-reset/partial (run.sh eval), into a copy of the README there, to
# look at the study so far without touching its record.
report() {
  local from=$HERE doc=$HERE/README.md analysis=$HERE/analysis suite folder
  if [[ ${PARTIAL:-} == 1 ]]; then
    from=$OUT/partial doc=$OUT/partial/README.md analysis=$OUT/partial/analysis
    cp "$HERE/README.md" "$doc"
  fi
  $PY -m mjxgrasp.analysis.tables "$from" "$doc" --baselines "$HERE/baselines" \
    --block summary --headline
  $PY -m mjxgrasp.analysis.tables "$from" "$doc" --baselines "$HERE/baselines" \
    --block study-40 --per-case
  $PY $HERE/report.py --evals "$from" --goals-only --baselines "$HERE/baselines" \
    --report "$doc" --block goals
  $PY $HERE/report.py --evals "$from" --seeds 0-3 --baselines "$HERE/baselines" \
    --report "$doc" --block pilot
  mkdir -p "$analysis"
  for suite in suite paper fresh unseen; do
    folder=$from/eval-$suite
    [[ -f $folder/summary.json ]] || continue
    {
      echo "# $PY -m mjxgrasp.analysis.seed_subsets $folder"
      $PY -m mjxgrasp.analysis.seed_subsets "$folder"
    } > "$analysis/seed-subsets-$suite.txt"
    {
      echo "# $PY -m mjxgrasp.analysis.versus_scripted $folder $HERE/baselines/scripted-$suite"
      $PY -m mjxgrasp.analysis.versus_scripted "$folder" "$HERE/baselines/scripted-$suite"
    } > "$analysis/versus-scripted-$suite.txt"
    {
      echo "# $PY -m mjxgrasp.analysis.shared_losses $folder"
      $PY -m mjxgrasp.analysis.shared_losses "$folder"
    } > "$analysis/shared-losses-$suite.txt"
    {
      echo "# $PY -m mjxgrasp.analysis.episode_ends $folder"
      $PY -m mjxgrasp.analysis.episode_ends "$folder"
    } > "$analysis/episode-ends-$suite.txt"
  done
  # where the held force comes from, on the thesis's cases (seeds 0-3 of every framework)
  {
    echo "# $PY -m mjxgrasp.analysis.held_grip $STUDY/actors --cases $PAPER --seeds 0-3 --check $from/eval-paper"
    $PY -m mjxgrasp.analysis.held_grip "$STUDY/actors" --cases "$PAPER" --seeds 0-3 \
      --check "$from/eval-paper"
  } > "$analysis/held-grip-paper.txt"
  echo "wrote the blocks of $doc and $analysis/"
}

case "${1:-}" in
  baselines) baselines "${@:2}" ;;
  tables) tables ;;
  close-time) $PY $HERE/close_time.py --envs 300 --seed 1 ;;
  part) [ $# -eq 4 ] || { echo "usage: $0 part FRAMEWORK FIRST COUNT" >&2; exit 2; }; part "$2" "$3" "$4" ;;
  round) [ $# -ge 3 ] || { echo "usage: $0 round FIRST COUNT [FRAMEWORK ...]" >&2; exit 2; }
    round "${@:2}" ;;
  round-train) [ $# -ge 3 ] || { echo "usage: $0 round-train FIRST COUNT [FRAMEWORK ...]" >&2; exit 2; }
    round_train "${@:2}" ;;
  eval-part) [ $# -ge 4 ] || { echo "usage: $0 eval-part FRAMEWORK FIRST COUNT [SUITE ...]" >&2; exit 2; }
    eval_part "$2" "$3" "$4" "${@:5}" ;;
  train-round) [ $# -ge 4 ] || { echo "usage: $0 train-round FIRST COUNT FRAMEWORK ..." >&2; exit 2; }
    train_round "${@:2}" ;;
  collect-round) [ $# -ge 4 ] || { echo "usage: $0 collect-round FIRST COUNT FRAMEWORK ..." >&2; exit 2; }
    collect_round "${@:2}" ;;
  parts) collected_parts ;;
  status) $PY -m mjxgrasp.train.parts status "$STUDY" ;;
  collected) [ $# -eq 4 ] || { echo "usage: $0 collected FRAMEWORK FIRST COUNT" >&2; exit 2; }
    is_collected "$2" "$3" "$4" ;;
  evaluated) [ $# -eq 4 ] || { echo "usage: $0 evaluated FRAMEWORK FIRST COUNT" >&2; exit 2; }
    is_evaluated "$2" "$3" "$4" ;;
  pilot) pilot ;;
  eval-pilot) eval_pilot ;;
  eval) evaluate ;;
  report) report ;;
  *) echo "usage: $0 baselines [SUITE ...]|tables|close-time|part FRAMEWORK FIRST COUNT|round FIRST COUNT [FRAMEWORK ...]|round-train FIRST COUNT [FRAMEWORK ...]|train-round FIRST COUNT FRAMEWORK ...|collect-round FIRST COUNT FRAMEWORK ...|parts|eval-part FRAMEWORK FIRST COUNT [SUITE ...]|status|pilot|eval-pilot|eval|report" >&2; exit 2 ;;
esac
