"""Data shipped with the package (package data, read with importlib.resources).

test_suite.csv: the project's seeded 240-case test suite, `cases.generate_test_suite(seed=0)`
written in the format of the thesis's paper_test_cases.csv (tests/test_cases.py checks that the
file and the generator agree); eval.py's default `--cases`.
"""

from __future__ import annotations

import pathlib
from importlib import resources

SUITE_FILE = "test_suite.csv"


def default_suite_path() -> pathlib.Path:
    """Path of the packaged 240-case suite (a file on disk, in the checkout or the install)."""
    path = resources.files(__name__) / SUITE_FILE
    if not isinstance(path, pathlib.Path):
        raise RuntimeError(f"mjxgrasp's {SUITE_FILE} is not a file on disk ({path!r})")
    return path
