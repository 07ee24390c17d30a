#!/usr/bin/env bash
# The squeezed-reset 40-seed study end to end (studies/squeezed-40/README.md):
#   bash studies/squeezed-40/study40.sh part FRAMEWORK              # one framework x 40 seeds (resumes), then collected
#   bash studies/squeezed-40/study40.sh part FRAMEWORK FIRST COUNT  # or its seeds FIRST .. FIRST+COUNT-1 only
#   bash studies/squeezed-40/study40.sh status                      # which parts are collected
#   bash studies/squeezed-40/study40.sh slurm [OPTIONS]             # the same parts as a Slurm job array
#       (python -m mjxgrasp.cluster submit: docs/cluster.md; OPTIONS: its --partition, --time, ...)
#   bash studies/squeezed-40/study40.sh train                       # or the whole study as one run (resumes runs/NAME)
#   bash studies/squeezed-40/study40.sh eval-part FRAMEWORK         # a collected part on the project's and the thesis's cases
#   FRESH_SEED=<never used> bash studies/squeezed-40/study40.sh eval  # every model and the zero action on three suites
# In parts: a CPU session here stops after 3 h, and its work tree (runs/, ignored) is not always
# there for the next, while one framework's 40 models train in about 2 h (20 in 1 h: a seed range
# trained apart holds the same models to float rounding, not bit for bit). A part trains
# runs/NAME-parts/FRAMEWORK[.seeds-SSS-EEE] and, once finished, `python -m mjxgrasp.train.parts collect` keeps
# its actors (RESULTS/actors, packed: one float16 file per framework), gzipped episode logs and TensorBoard scalars
# (RESULTS/training) for committing. The parts hold the models one run of the whole study
# trains, bit for bit (tests/test_study.py::test_a_study_trained_in_parts_holds_the_same_models_as_one_run).
# NAME (default study-40) names runs/NAME; RESULTS (default runs/NAME-results) is the collected record; CONFIG (default studies/squeezed-40/config.toml:
# the squeezed reset, chunked for a machine that stops) is the run's config file. eval writes
# RESULTS/eval-{suite,paper,fresh} and the zero action's RESULTS/baselines/scripted-{suite,
# paper,fresh}; the fresh suite is drawn from FRESH_SEED (eval.py --suite-seed), a seed chosen after
# the models are final. It evaluates the collected parts (eval.py --actors) where there are any,
# otherwise the whole run (exporting its actors). Parts are evaluated on the two known suites as
# they are collected (eval-part: RESULTS/eval-parts/{suite,paper}/FRAMEWORK, cases.csv
# gzipped) and merged by eval (python -m mjxgrasp.evaluate.merge: the rows and figures of one
# evaluation of every framework, tests/test_eval.py); eval evaluates any part not yet done, and
# refuses to draw the fresh suite before every part is collected (PARTIAL=1 overrides). The fresh
# suite is evaluated a framework at a time too (RESULTS/eval-parts/fresh-SEED/FRAMEWORK), so a
# stop loses one framework's evaluation at most: rerun eval with the same FRESH_SEED.
# This folder's record was made with RESULTS=results/study-40, then moved here: the actors packed
# into actors/ (float16, one file per framework: python -m mjxgrasp.evaluate.pack RESULTS/eval-suite/actors
# studies/squeezed-40/actors), the merged cases tables recompressed (xz -9e) and eval-parts/ dropped
# (merged whole into eval-*/).
set -euo pipefail
shopt -s nullglob
cd "$(dirname "$0")/../.."
name=${NAME:-study-40}
config=${CONFIG:-studies/squeezed-40/config.toml}
run=runs/$name
results=${RESULTS:-runs/$name-results}
paper=../shared/reference/paper_test_cases.csv
py=.venv/bin/python
usage() {
    echo "usage: bash studies/squeezed-40/study40.sh part FRAMEWORK [FIRST COUNT] | eval-part FRAMEWORK | status | train | eval | slurm [OPTIONS]" >&2
    exit 2
}
# a collected part on the given suites (default: the project's suite and the thesis's cases;
# fresh-SEED: the suite drawn from SEED), each unless already done
eval_part() {
    local framework=$1 suite cases out suites=("${@:2}")
    ((${#suites[@]})) || suites=(suite paper)
    for suite in "${suites[@]}"; do
        out=$results/eval-parts/$suite/$framework
        [[ -f $out/summary.json && -f $out/cases.csv.gz ]] && continue
        case $suite in
        suite) cases=(--cases mjxgrasp/data/test_suite.csv) ;;
        paper) cases=(--cases "$paper") ;;
        fresh-*) cases=(--suite-seed "${suite#fresh-}") ;;
        esac
        $py eval.py --actors "$results/actors" --frameworks "$framework" "${cases[@]}" \
            --out "$out" --no-plots --force --no-progress
        gzip -n -f "$out/cases.csv"
    done
}
# the frameworks collected with all 40 seeds (a framework's seed ranges joined)
collected() {
    $py -m mjxgrasp.train.parts status "$results" | sed -n 's/^collected: //p' | tr ' ' '\n' | grep -v '^-$' || true
}
case ${1:-} in
part)
    framework=${2:-}
    [[ -n $framework ]] || usage
    first=${3:-0}
    count=${4:-40}
    [[ $first =~ ^[0-9]+$ && $count =~ ^[0-9]+$ && $count -ge 1 && $((first + count)) -le 40 ]] || {
        echo "part $framework $first $count: FIRST and COUNT must be integers in the study's seeds 0-39" >&2
        exit 2
    }
    part=runs/$name-parts/$framework
    ((first == 0 && count == 40)) || part=$(printf '%s.seeds-%03d-%03d' "$part" "$first" $((first + count - 1)))
    resume=()
    [[ -f $part/checkpoint.npz ]] && resume=(--resume)
    $py train.py --frameworks "$framework" --seeds "$count" --first-seed "$first" --config "$config" \
        --out "$part" "${resume[@]}"
    $py -m mjxgrasp.train.parts collect "$part" "$results"
    ;;
eval-part)
    [[ -n ${2:-} ]] && collected | grep -qx -- "$2" || {
        echo "eval-part needs a framework collected with all 40 seeds; collected: $(collected | tr '\n' ' ')" >&2
        $py -m mjxgrasp.train.parts status "$results" >&2
        exit 2
    }
    eval_part "$2"
    ;;
status)
    $py -m mjxgrasp.train.parts status "$results"
    ;;
slurm)
    # one task per framework (its 40 models bit for bit as one run), collected into RESULTS
    # and evaluated on the project's suite and the thesis's cases by the job after the array
    $py -m mjxgrasp.cluster submit --out "runs/$name-slurm" --name "$name" --config "$config" \
        --frameworks all --seeds 40 --seeds-per-task 40 --results "$results" \
        --suite suite --suite "$paper" "${@:2}"
    ;;
train)
    resume=()
    [[ -f $run/checkpoint.npz ]] && resume=(--resume)
    $py train.py --frameworks all --seeds 40 --config "$config" --out "$run" "${resume[@]}"
    ;;
eval)
    [[ -n ${FRESH_SEED:-} ]] || { echo "set FRESH_SEED to a seed no suite has used" >&2; exit 2; }
    in_parts=false
    [[ -d $results/training/runs ]] && in_parts=true
    if $in_parts; then
        models=(--actors "$results/actors")
        export=()
    else
        models=(--run "$run")
        export=(--export)
    fi
    if $in_parts; then
        # the fresh suite is drawn once, for the final models: every part first (PARTIAL=1 skips)
        $py -m mjxgrasp.train.parts status "$results" --complete || [[ ${PARTIAL:-} == 1 ]] || {
            echo "collect every part first (bash studies/squeezed-40/study40.sh part FRAMEWORK), or PARTIAL=1" >&2
            exit 2
        }
        # the fresh suite too, a framework at a time: a stop keeps the frameworks done (rerun to
        # go on), and one fresh suite only, so no seed is drawn until one gives a wanted result
        fresh=fresh-$FRESH_SEED
        for done in "$results"/eval-parts/fresh-*; do
            [[ ${done##*/} == "$fresh" ]] || {
                echo "$done holds another fresh suite: go on with FRESH_SEED=${done##*/fresh-}" >&2
                exit 2
            }
        done
        frameworks=($(collected))
        # the known suites merged first, then the fresh one
        for suites in "suite paper" "$fresh"; do
            for framework in "${frameworks[@]}"; do
                eval_part "$framework" $suites
            done
            for suite in $suites; do
                $py -m mjxgrasp.evaluate.merge "$results/eval-${suite%%-*}" \
                    "${frameworks[@]/#/$results/eval-parts/$suite/}" --force
                gzip -n -f "$results/eval-${suite%%-*}/cases.csv"  # 280 models: 15 MB as text
            done
        done
    else
        $py eval.py "${models[@]}" --out "$results/eval-suite" "${export[@]}" --force --no-progress
        $py eval.py "${models[@]}" --cases "$paper" --out "$results/eval-paper" --force --no-progress
        $py eval.py "${models[@]}" --suite-seed "$FRESH_SEED" --out "$results/eval-fresh" --force --no-progress
    fi
    if $in_parts; then
        $py -m mjxgrasp.train.parts curves "$results" "$results/eval-suite/training_curves.png"
    fi
    base=$results/baselines
    $py eval.py --policy scripted --out "$base/scripted-suite" --force --no-progress
    $py eval.py --policy scripted --cases "$paper" --out "$base/scripted-paper" --force --no-progress
    $py eval.py --policy scripted --suite-seed "$FRESH_SEED" --out "$base/scripted-fresh" --force --no-progress
    ;;
*)
    usage
    ;;
esac
