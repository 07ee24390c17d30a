"""`python -m mjxgrasp.evaluate`, the `mjxgrasp-eval` script and eval.py: the evaluation CLI.

MuJoCo picks its GL back-end when it is first imported, so `main` sets the offscreen default
(OSMesa, unless the caller set MUJOCO_GL / PYOPENGL_PLATFORM) before it imports the CLI, which
imports mujoco; nothing else in the package sets them.
"""

from __future__ import annotations

import os
import sys


def main(argv: list[str] | None = None) -> int:
    """Run the evaluation CLI (mjxgrasp.evaluate.cli) with offscreen rendering set up."""
    os.environ.setdefault("MUJOCO_GL", "osmesa")
    os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
    from mjxgrasp.evaluate import cli

    return cli.main(argv)


if __name__ == "__main__":
    sys.exit(main())
