#!/usr/bin/env bash
# How the study's parts were run on machines whose sessions end (each lost what it had not
# committed): one step after another until DEADLINE (seconds since the epoch), each collection
# and each evaluation committed as it lands, from the repository root:
#   setsid nohup bash studies/thesis-reset/chain.sh "$(date -d '+160 min' +%s)" &
# Per 4-seed range: the frameworks not yet collected, up to 3 at a time and as many as fit before
# the deadline, in one run (run.sh round-train), then each framework's part evaluated (run.sh
# eval-part). Progress in runs/thesis-reset/chain/progress; `touch runs/thesis-reset/chain/STOP`
# stops it after the current step. The times it plans with are measured (README.md, "Timing"),
# and raised to a step's own time where that was slower.
set -uo pipefail
cd "$(dirname "$0")/../.."
DEADLINE=${1:?usage: chain.sh DEADLINE_EPOCH_SECONDS}
[[ $DEADLINE =~ ^[0-9]+$ ]] || { echo "chain.sh: DEADLINE must be seconds since the epoch" >&2; exit 2; }
PY=${PY:-.venv/bin/python}
HERE=studies/thesis-reset
STUDY=$HERE/study
LOGS=runs/thesis-reset/chain
FRAMEWORKS=(epsdelta-full binary-full epsdelta-none epsdelta-normal delta-full eps-full epsdelta-binary)
# rounds of at most 3 frameworks (12 models): the cheapest per model measured (README.md, "Timing")
MAX_FRAMEWORKS=${MAX_FRAMEWORKS:-3}
PER_MODEL=${PER_MODEL:-110}   # s of training a model in a round of 12 (measured: 1297 s)
PER_EVAL=${PER_EVAL:-150}     # s to evaluate a 4-model part on the three suites (measured: 92-183 s)
mkdir -p "$LOGS"

log() { echo "$(date +%T) $*" >> "$LOGS/progress"; }
left() { echo $((DEADLINE - $(date +%s))); }
stopped() { [[ -e $LOGS/STOP ]] && { log "stopped"; exit 0; }; }
run() { env PY="$PY" bash "$HERE/run.sh" "$@"; }

commit() {
  git add "$STUDY" && git commit -q -m "$1" -- "$STUDY" || {
    git diff --quiet HEAD -- "$STUDY" || { log "commit failed: $1"; exit 1; }
  }
}

# a step slower than planned (a slower machine) raises its planned time for the rest of the run
slower() {
  local -n planned=$1
  (($2 > planned)) && { planned=$2; log "planning with $1 = $2 s from now on"; }
  return 0
}

collected() { run collected "$1" "$2" 4; }
evaluated() { run evaluated "$1" "$2" 4; }

# every collected, not yet evaluated part of the range FIRST..FIRST+3
evaluate_range() {
  local first=$1 framework start took
  for framework in "${FRAMEWORKS[@]}"; do
    evaluated "$framework" "$first" && continue
    collected "$framework" "$first" || continue
    (($(left) > PER_EVAL)) || { log "deadline: $framework $first not evaluated"; exit 0; }
    stopped
    start=$(date +%s)
    run eval-part "$framework" "$first" 4 > "$LOGS/eval-$framework-$first.log" 2>&1 || {
      log "eval $framework $first failed ($LOGS/eval-$framework-$first.log)"
      exit 1
    }
    took=$(($(date +%s) - start))
    log "evaluated $framework $first in $took s"
    slower PER_EVAL "$took"
    commit "thesis-reset study: seeds $first-$((first + 3)) of $framework evaluated on the known suites"
  done
}

for first in $(seq 0 4 36); do
  evaluate_range "$first"
  while :; do
    todo=()
    for framework in "${FRAMEWORKS[@]}"; do
      collected "$framework" "$first" || todo+=("$framework")
    done
    ((${#todo[@]})) || break
    k=$((${#todo[@]} < MAX_FRAMEWORKS ? ${#todo[@]} : MAX_FRAMEWORKS))
    while ((k > 0 && k * 4 * PER_MODEL + 300 + k * PER_EVAL > $(left))); do k=$((k - 1)); done
    ((k > 0)) || { log "deadline: no further round fits"; exit 0; }
    stopped
    todo=("${todo[@]:0:k}")
    log "round $first: ${todo[*]} ($(left) s left)"
    start=$(date +%s)
    run round-train "$first" 4 "${todo[@]}" > "$LOGS/round-$first.log" 2>&1 || {
      log "round $first failed ($LOGS/round-$first.log)"
      exit 1
    }
    took=$(($(date +%s) - start))
    log "round $first trained and collected in $took s"
    slower PER_MODEL $(((took - 300) / (k * 4)))
    commit "thesis-reset study: seeds $first-$((first + 3)) of ${todo[*]} collected (run.sh round-train $first 4)"
    evaluate_range "$first"
  done
done
log "every part collected and evaluated: next, UNSEEN_SEED=S run.sh eval, then run.sh report"
