#!/usr/bin/env bash
# How the study's parts were run on machines whose sessions end (each lost what it had not
# committed): jobs in SLOTS processes at once until DEADLINE (seconds since the epoch), each
# collection and each evaluation committed as it lands, from the repository root:
#   setsid nohup bash studies/thesis-reset/chain.sh "$(date -d '+155 min' +%s)" &
# A job is either the evaluation of a collected part (run.sh eval-part; these go first) or the
# training of up to 3 not yet collected frameworks of the lowest 4-seed range in one run
# (run.sh train-round), then collected (run.sh collect-round). Two processes at once: one
# training process leaves about a third of this machine's 2 cores idle (it waits on its own
# physics callbacks), and a second one beside it raised the models trained per hour by about
# half (README.md, "Timing"). A job starts only if its planned time fits before the deadline;
# the times it plans with are measured, and raised to a job's own time where that was slower.
# Collections and commits take a lock, and a commit names only its job's files, so a job
# running beside it never lands in another's commit. Progress in runs/thesis-reset/chain/
# progress; `touch runs/thesis-reset/chain/STOP` starts no further job (the running ones end).
set -uo pipefail
cd "$(dirname "$0")/../.."
DEADLINE=${1:?usage: chain.sh DEADLINE_EPOCH_SECONDS}
[[ $DEADLINE =~ ^[0-9]+$ ]] || { echo "chain.sh: DEADLINE must be seconds since the epoch" >&2; exit 2; }
PY=${PY:-.venv/bin/python}
HERE=studies/thesis-reset
STUDY=$HERE/study
LOGS=runs/thesis-reset/chain
LOCK=$LOGS/lock
FRAMEWORKS=(epsdelta-full binary-full epsdelta-none epsdelta-normal delta-full eps-full epsdelta-binary)
SLOTS=${SLOTS:-2}
MAX_FRAMEWORKS=${MAX_FRAMEWORKS:-3}
# s of training a model in a round of 12 beside another job (measured: 3640 s, 303 s a model)
PER_MODEL=${PER_MODEL:-300}
PER_ROUND=300 # s a run spends apart from its models (compile, collection)
# s to evaluate a 4-model part on the three suites beside another job
PER_EVAL=${PER_EVAL:-300}
mkdir -p "$LOGS"

log() { echo "$(date +%T) $*" >> "$LOGS/progress"; }
left() { echo $((DEADLINE - $(date +%s))); }
run() { env PY="$PY" bash "$HERE/run.sh" "$@"; }
range_name() { printf 'seeds-%03d-%03d' "$1" $(($1 + 3)); }

# commit exactly these paths, those that exist (under the lock); nothing to commit is no
# failure; a git command of someone else's holding the index is waited for (3 tries)
commit() {
  local message=$1 path paths=() try
  shift
  for path in "$@"; do [[ -e $path ]] && paths+=("$path"); done
  for try in 1 2 3; do
    git add -- "${paths[@]}" && git commit -q -m "$message" -- "${paths[@]}" && return 0
    git diff --quiet HEAD -- "${paths[@]}" && return 0
    sleep 10
  done
  return 1
}

# what a part's collection writes into $STUDY
part_files() {
  local framework=$1 first=$2 seed files=("$STUDY/actors/$framework.npz")
  for seed in $(seq "$first" $((first + 3))); do
    files+=("$STUDY/training/logs/$framework/$(printf 'seed_%03d' "$seed").csv.gz")
  done
  files+=("$STUDY/training/tensorboard/$framework.$(range_name "$first")")
  files+=("$STUDY/training/runs/$framework.$(range_name "$first").json")
  printf '%s\n' "${files[@]}"
}

# the jobs, each run in the background in its own subshell
train_job() {
  local first=$1 framework files=()
  shift
  run train-round "$first" 4 "$@" > "$LOGS/round-$first-$(IFS=+; echo "$*").log" 2>&1 || return 1
  for framework in "$@"; do mapfile -t -O "${#files[@]}" files < <(part_files "$framework" "$first"); done
  (
    flock 9
    run collect-round "$first" 4 "$@" >> "$LOGS/round-$first-$(IFS=+; echo "$*").log" 2>&1 &&
      commit "thesis-reset study: seeds $first-$((first + 3)) of $* collected (run.sh train-round $first 4 $*)" \
        "${files[@]}"
  ) 9> "$LOCK"
}

# what a part's evaluation writes into $STUDY
eval_files() {
  local suite
  for suite in suite paper fresh; do
    echo "$STUDY/eval-parts/$suite/$1.$(range_name "$2")"
    [[ -f $STUDY/eval-parts/$suite/suite.csv ]] && echo "$STUDY/eval-parts/$suite/suite.csv"
  done
  return 0
}

eval_job() {
  local framework=$1 first=$2 files=()
  run eval-part "$framework" "$first" 4 > "$LOGS/eval-$framework-$first.log" 2>&1 || return 1
  mapfile -t files < <(eval_files "$framework" "$first")
  (
    flock 9
    commit "thesis-reset study: seeds $first-$((first + 3)) of $framework evaluated on the known suites" \
      "${files[@]}"
  ) 9> "$LOCK"
}

declare -A jobs=() started=() models=() # pid -> what it does, when it started, its models
busy=" "                                 # "framework:first" of every running job

# a step slower than planned (a slower machine) raises its planned time from now on
slower() {
  local -n planned=$1
  (($2 > planned)) && { planned=$2; log "planning with $1 = $2 s from now on"; }
  return 0
}

launch() {
  local kind=$1
  shift
  "${kind}_job" "$@" &
  jobs[$!]="$kind $*"
  started[$!]=$(date +%s)
  log "started $kind $* ($(left) s left)"
}

# start the next job that fits before the deadline; false if there is none
next_job() {
  local framework first todo=() k parts
  parts=$(run parts) || return 1
  # evaluations first: a collected part not yet evaluated and not running
  while read -r framework first; do
    [[ -n $framework && $busy != *" $framework:$first "* ]] || continue
    run evaluated "$framework" "$first" 4 && continue
    ((PER_EVAL < $(left))) || { log "deadline: $framework $first not evaluated"; continue; }
    busy+="$framework:$first "
    launch eval "$framework" "$first"
    return 0
  done <<< "$parts"
  # then training: the lowest range's frameworks not collected and not running, up to 3
  for first in $(seq 0 4 36); do
    todo=()
    for framework in "${FRAMEWORKS[@]}"; do
      [[ $'\n'$parts$'\n' == *$'\n'"$framework $first"$'\n'* || $busy == *" $framework:$first "* ]] ||
        todo+=("$framework")
    done
    ((${#todo[@]})) || continue
    k=$((${#todo[@]} < MAX_FRAMEWORKS ? ${#todo[@]} : MAX_FRAMEWORKS))
    while ((k > 0 && k * 4 * PER_MODEL + PER_ROUND + k * PER_EVAL > $(left))); do k=$((k - 1)); done
    ((k > 0)) || { log "deadline: no further round fits"; return 1; }
    todo=("${todo[@]:0:k}")
    for framework in "${todo[@]}"; do busy+="$framework:$first "; done
    launch train "$first" "${todo[@]}"
    models[$!]=$((k * 4))
    return 0
  done
  return 1
}

# a collection or an evaluation that landed after its chain ended (a session's end) is committed
# first: the complete ones only (a part is collected once its record is written, evaluated once
# every suite's summary and cases are)
recover() {
  local parts framework first files=()
  [[ -n $(git status --porcelain -- "$STUDY") ]] || return 0
  parts=$(run parts) || return 1
  while read -r framework first; do
    [[ -n $framework ]] || continue
    mapfile -t -O "${#files[@]}" files < <(part_files "$framework" "$first")
    run evaluated "$framework" "$first" 4 &&
      mapfile -t -O "${#files[@]}" files < <(eval_files "$framework" "$first")
  done <<< "$parts"
  ((${#files[@]})) || return 0
  commit "thesis-reset study: collections and evaluations an ended chain left uncommitted" \
    "${files[@]}" && log "committed what an ended chain left uncommitted"
}

recover || { log "could not commit what an ended chain left uncommitted"; exit 1; }
failed=0
while :; do
  while ((${#jobs[@]} < SLOTS && !failed)) && [[ ! -e $LOGS/STOP ]] && next_job; do :; done
  ((${#jobs[@]})) || break
  wait -n -p pid
  rc=$?
  took=$(($(date +%s) - started[$pid]))
  read -r kind first rest <<< "${jobs[$pid]}"
  if ((rc)); then
    log "failed ($rc, $took s): ${jobs[$pid]} (its log in $LOGS)"
    failed=1
  else
    log "done in $took s: ${jobs[$pid]}"
    if [[ $kind == train ]]; then
      slower PER_MODEL $(((took - PER_ROUND) / models[$pid]))
    else
      slower PER_EVAL "$took"
    fi
  fi
  # the job's frameworks are free again
  if [[ $kind == train ]]; then
    for framework in $rest; do busy=${busy/ $framework:$first / }; done
  else
    busy=${busy/ $first:$rest / }
  fi
  unset "jobs[$pid]" "started[$pid]" "models[$pid]"
done
[[ -e $LOGS/STOP ]] && log "stopped"
((failed)) && exit 1
# every part of every framework collected (70) and evaluated
all_done() {
  local parts framework first
  parts=$(run parts) || return 1
  (($(grep -c . <<< "$parts") == 7 * 10)) || return 1
  while read -r framework first; do
    run evaluated "$framework" "$first" 4 || return 1
  done <<< "$parts"
}

if all_done; then
  log "every part collected and evaluated: next, UNSEEN_SEED=S run.sh eval, then run.sh report"
else
  log "no further job before the deadline"
fi
