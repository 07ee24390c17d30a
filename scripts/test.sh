#!/usr/bin/env bash
# The test command: lint, format check, then the whole test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
export MUJOCO_GL="${MUJOCO_GL:-osmesa}" PYOPENGL_PLATFORM="${PYOPENGL_PLATFORM:-osmesa}"
.venv/bin/ruff check .
.venv/bin/ruff format --check .
# two workers, one test file each at a time: module fixtures (compiled envs) stay shared, and the
# compile-bound MJX files run beside the rest
.venv/bin/python -m pytest -n 2 --dist loadfile "$@"
