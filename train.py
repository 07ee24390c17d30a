"""Train grasp-refinement SAC models (see `python train.py --help`)."""

import sys

from mjxgrasp.train.cli import main

if __name__ == "__main__":
    sys.exit(main())
