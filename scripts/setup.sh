#!/usr/bin/env bash
# One-command set-up on a fresh Debian machine: system packages for offscreen
# rendering, then .venv/ at the repo root with the pinned, tested versions.
set -euo pipefail
cd "$(dirname "$0")/.."
if command -v apt-get >/dev/null 2>&1; then
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  if ! dpkg -s libosmesa6 >/dev/null 2>&1; then
    $SUDO apt-get update -qq
    $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libosmesa6 libgl1 >/dev/null
  fi
fi
PY="${PYTHON:-python3}"
[ -x .venv/bin/python ] || "$PY" -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q -r requirements.lock
.venv/bin/python -m pip install -q --no-deps -e .
.venv/bin/python -c "import jax, mujoco, mujoco.mjx, mjxgrasp; print('mjxgrasp ready: jax', jax.__version__, 'mujoco', mujoco.__version__)"
