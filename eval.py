"""Test trained grasp-refinement models on the 240-case suite: `python eval.py --help`."""

import sys

from mjxgrasp.evaluate.cli import main

if __name__ == "__main__":
    sys.exit(main())
