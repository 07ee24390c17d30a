"""`python -m mjxgrasp.train` and the `mjxgrasp-train` script: train.py's command line."""

from __future__ import annotations

import sys

from mjxgrasp.train.cli import main

if __name__ == "__main__":
    sys.exit(main())
