"""The output folder check that train.py and eval.py run first, before anything is built."""

from __future__ import annotations

import os


def out_folder_problem(out: str, flag: str = "--out") -> str | None:
    """Why `out` cannot be, or be made, a folder this process writes in; None when it can.

    Checked without creating anything: an empty name (the working directory itself), an existing file, a path under a file, and a folder
    (or the nearest existing parent of a missing one) without write and search permission for
    this process's effective user (so also a read-only mount).
    """
    if not out.strip():
        return f"{flag} must name a folder, got {out!r}"
    path = os.path.abspath(out)
    if os.path.exists(path) and not os.path.isdir(path):
        return f"{flag} {out} is a file, not a folder: choose a folder path"
    probe = path
    while not os.path.lexists(probe):
        probe = os.path.dirname(probe)
    if not os.path.isdir(probe):
        return (
            f"{flag} {out}: {probe} is a file, so no folder can be made under it: choose a "
            "folder path"
        )
    effective = os.access in os.supports_effective_ids
    if not os.access(probe, os.W_OK | os.X_OK, effective_ids=effective):
        return f"{flag} {out}: no permission to write in {probe}: choose a folder you can write to"
    return None
