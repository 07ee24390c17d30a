#!/usr/bin/env bash
# One-command set-up on a fresh Debian machine: system packages for offscreen rendering and a
# one-node Slurm cluster (slurm-wlm, munge: tests/test_cluster.py, docs/cluster.md), then .venv/
# at the repo root with the pinned, tested versions.
#   bash scripts/setup.sh          # everything
#   bash scripts/setup.sh --slurm  # only the two Slurm packages
set -euo pipefail
cd "$(dirname "$0")/.."
case ${1:-} in
"") packages=(libosmesa6 libgl1 slurm-wlm munge) ;;
--slurm) packages=(slurm-wlm munge) ;;
*) echo "usage: bash scripts/setup.sh [--slurm]" >&2; exit 2 ;;
esac
if command -v apt-get >/dev/null 2>&1; then
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  missing=()
  for package in "${packages[@]}"; do
    dpkg -s "$package" >/dev/null 2>&1 || missing+=("$package")
  done
  if ((${#missing[@]})); then
    $SUDO apt-get update -qq
    $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >/dev/null
  fi
elif [ "${1:-}" = --slurm ]; then
  echo "no apt-get here: install Slurm (slurmctld, slurmd, client commands) and munge with this system's packages" >&2
  exit 1
fi
[ "${1:-}" = --slurm ] && exit 0
PY="${PYTHON:-python3}"
[ -x .venv/bin/python ] || "$PY" -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q -r requirements.lock
.venv/bin/python -m pip install -q --no-deps -e .
.venv/bin/python -c "import jax, mujoco, mujoco.mjx, mjxgrasp; print('mjxgrasp ready: jax', jax.__version__, 'mujoco', mujoco.__version__)"
