#!/usr/bin/env bash
# The GPU figures in one prepared run (docs/benchmarks.md, "GPU"), one line per figure:
#   physics steps/s of warp and mjx at B = 1024, 4096, 16384 (bench/backends.py),
#   env policy steps/s on warp (bench/env.py),
#   SAC model-updates/s at 28 and 280 vmapped models (bench/sac.py),
#   end-to-end training env-steps/s at 280 models on warp, with the projected full study
#   (bench/train.py).
# Usage:
#   bash bench/gpu.sh [OUT.txt]          on a GPU machine (finishes in under 8 minutes)
#   bash bench/gpu.sh --tiny [OUT.txt]   the same script on a CPU, tiny sizes (a check of the
#                                        script, minutes; its figures mean nothing)
# PY picks the interpreter (default .venv/bin/python). Each part runs under what is left of an
# 8-minute budget, most important first (warp, then env, learner, training, mjx), so a slow
# compile costs the parts after it and never the whole run; a part cut short says so.
set -uo pipefail
cd "$(dirname "$0")/.."
PY="${PY:-.venv/bin/python}"
tiny=0
if [[ "${1:-}" == "--tiny" ]]; then tiny=1; shift; fi
out="${1:-bench-gpu-$(date -u +%Y%m%d-%H%M).txt}"
budget="${GPU_BUDGET_S:-470}"
if ((tiny)); then
  batches="24 48 96"; mjx_batches="24"; env_batches="24"; sac_models="2 4"; train_models=2
  budget="${GPU_BUDGET_S:-1800}"
else
  batches="1024 4096 16384"; mjx_batches="$batches"; env_batches="1024 4096"; sac_models="28 280"
  train_models=280
fi
export PYTHONUNBUFFERED=1 XLA_PYTHON_CLIENT_PREALLOCATE="${XLA_PYTHON_CLIENT_PREALLOCATE:-false}"
start=$SECONDS

part() {  # part NAME COMMAND...: run under the remaining budget
  local name=$1; shift
  local left=$((budget - (SECONDS - start)))
  echo "## $name"
  if ((left < 20)); then echo "skipped: budget spent ($budget s)"; return; fi
  timeout --signal=INT "$left" "$@"
  local rc=$?
  if ((rc == 124 || rc == 130)); then echo "cut short: budget of $budget s spent"; fi
  if ((rc != 0 && rc != 124 && rc != 130)); then echo "failed: exit $rc"; fi
}

{
  echo "# $(date -u '+%Y-%m-%d %H:%M UTC') $(nproc) cores; GPU: $(nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader 2>/dev/null || echo none)"
  $PY -c "import jax, mujoco; print('# jax', jax.__version__, jax.devices(), 'mujoco', mujoco.__version__)"
  part "physics: warp" $PY bench/backends.py --physics warp --batch $batches
  part "env: warp" $PY bench/env.py --physics warp --batch $env_batches --steps 3
  part "SAC learner" $PY bench/sac.py --models $sac_models --no-sb3 --iters 2
  part "training end to end: warp" $PY bench/train.py --models $train_models --iters 2 --physics warp
  part "physics: mjx" $PY bench/backends.py --physics mjx --batch $mjx_batches
  echo "# total $((SECONDS - start)) s"
} 2>&1 | grep --line-buffered -v '^WARNING: Nan\|^$\|Could not find or load the NVIDIA CUDA driver' | tee "$out"
