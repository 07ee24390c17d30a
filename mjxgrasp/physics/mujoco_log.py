"""MuJoCo's own log (warnings such as "Nan, Inf or huge value in QACC") routed to a run's folder.

MuJoCo writes its warnings to the terminal and to MUJOCO_LOG.TXT in the working directory. The
training and evaluation commands send them to `<out>/mujoco.log` instead and count them: each is
an unstable simulation that the env contains (the episode is marked failed and kept out of the
replay buffer), so they are worth a number in the summary, not a screen of text.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager

import mujoco


class WarningCount:
    """The number of MuJoCo warnings written to the log inside the block (read after it)."""

    def __init__(self, path: str) -> None:
        self.path = path
        self.start = os.path.getsize(path) if os.path.isfile(path) else 0
        self.count = 0

    def finish(self) -> None:
        if not os.path.isfile(self.path):
            return
        with open(self.path, "rb") as handle:
            handle.seek(self.start)
            self.count = sum(line.startswith(b"WARNING") for line in handle)


@contextmanager
def mujoco_log_to(path: str | os.PathLike) -> Iterator[WarningCount]:
    """Inside the block MuJoCo logs to `path` only (not the terminal, not MUJOCO_LOG.TXT); the
    previous settings come back after it. `path` exists from the start (empty without warnings).
    Yields a WarningCount filled in on exit."""
    path = os.path.abspath(os.fspath(path))
    os.makedirs(os.path.dirname(path), exist_ok=True)
    open(path, "a").close()  # always there: an empty log says no warnings, not a lost file
    config = mujoco.MjLogConfig.get()
    before = (config.logfile, config.logto_console, config.logto_file)
    config.logfile, config.logto_console, config.logto_file = path, False, True
    mujoco.MjLogConfig.set(config)
    counter = WarningCount(path)
    try:
        yield counter
    finally:
        config = mujoco.MjLogConfig.get()
        config.logfile, config.logto_console, config.logto_file = before
        mujoco.MjLogConfig.set(config)
        counter.finish()
