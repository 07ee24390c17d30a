#!/usr/bin/env bash
# Every benchmark in one run, one after another on the same machine, each printing its lines into
# one dated file (docs/benchmarks.md's single table is made from such a file). Usage:
#   bash bench/all.sh [OUT.txt]        (default: bench-results-YYYYMMDD-HHMM.txt)
# Run it on a quiet machine: the ratios inside each script are measured side by side, the absolute
# figures move with the load.
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-bench-results-$(date -u +%Y%m%d-%H%M).txt}"
py=.venv/bin/python
{
  echo "# $(date -u '+%Y-%m-%d %H:%M UTC') $(uname -m), $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg)"
  echo "## metrics (vs scipy Qhull / numpy loops)"; $py bench/metrics.py --batch 256 4096
  echo "## physics (vs raw MuJoCo C)"; $py bench/physics.py --batch 64 256 1024 --no-mjx
  echo "## physics without the no-slip solver"; $py bench/physics.py --batch 1024 --no-mjx --noslip 0
  echo "## env"; $py bench/env.py --physics c --batch 64 256 --steps 6
  echo "## SAC (vs stable-baselines3)"; $py bench/sac.py --models 1 28 280
  echo "## training end to end"; $py bench/train.py --models 4 28 --iters 2 --physics c
} 2>&1 | grep -v '^WARNING: Nan\|^$' | tee "$out"
