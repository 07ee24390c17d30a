"""Test trained grasp-refinement models on the 240-case suite: `python eval.py --help`."""

import sys

from mjxgrasp.evaluate.__main__ import main

if __name__ == "__main__":
    sys.exit(main())
