#!/usr/bin/env bash
# The committed models and baselines re-run under the corrected C physics (issue 14: the C
# back-end now writes the object's dof_M0 / subtree mass, and the spheres' fields to the sphere;
# docs/physics.md). The models were trained under the old physics; this measures what the
# corrected physics does to the same actors. Output: results/physics-fix/<name>/ (eval.py's).
# OUT=results/earlier-studies PROTOCOL=current re-runs the same under today's physics and test
# protocol (issue 19's grip and retries: eval.py --test-protocol current), for the comparison
# with the 40-seed study; with FRESH_SEED set, also on the fresh suite of that seed.
set -euo pipefail
cd "$(dirname "$0")/.."
py=.venv/bin/python
paper=../shared/reference/paper_test_cases.csv
out=${OUT:-results/physics-fix}
protocol=${PROTOCOL:-trained}
run() {
    local name=$1
    shift
    [ -f "$out/$name/summary.md" ] ||
        $py eval.py --no-plots --physics c --test-protocol "$protocol" --out "$out/$name" "$@"
}
run scripted-suite --policy scripted
run scripted-paper --policy scripted --cases "$paper"
run cpu-study-suite --actors results/cpu-study/eval-suite/actors
run cpu-study-wrist-suite --actors results/cpu-study-wrist/eval-suite/actors
run cpu-study-paper --actors results/cpu-study/eval-suite/actors --cases "$paper"
run cpu-study-wrist-paper --actors results/cpu-study-wrist/eval-suite/actors --cases "$paper"
if [[ -n ${FRESH_SEED:-} ]]; then
    shopt -s nullglob
    for done_before in "$out"/*-fresh/summary.json; do
        grep -q "seed=$FRESH_SEED," "$done_before" || {
            echo "$done_before holds another fresh suite than seed $FRESH_SEED's" >&2
            exit 2
        }
    done
    run scripted-fresh --policy scripted --suite-seed "$FRESH_SEED"
    run cpu-study-fresh --actors results/cpu-study/eval-suite/actors --suite-seed "$FRESH_SEED"
    run cpu-study-wrist-fresh --actors results/cpu-study-wrist/eval-suite/actors --suite-seed "$FRESH_SEED"
fi
