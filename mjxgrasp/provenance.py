"""Where a result came from: the git commit of the code that made it, and whether the checkout
had uncommitted changes to tracked files (recorded in eval.py's summary.json)."""

from __future__ import annotations

import os
import subprocess

# the checkout this package runs from (an editable install, as scripts/setup.sh makes)
PACKAGE_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def git_state(path: str | None = None) -> dict[str, str | bool | None]:
    """{'git_commit': HEAD's sha, 'git_dirty': whether tracked files differ from it} of the git
    repository holding `path` (default: this package's checkout); both None where git or the
    repository is absent (an installed copy, a tarball). Untracked files do not count."""

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", "--no-optional-locks", *args],
            cwd=path or PACKAGE_ROOT,
            capture_output=True,
            text=True,
            timeout=30,
            check=True,
        ).stdout.strip()

    try:
        commit = git("rev-parse", "--verify", "HEAD")
        dirty = bool(git("status", "--porcelain", "--untracked-files=no"))
    except (OSError, subprocess.SubprocessError):
        return {"git_commit": None, "git_dirty": None}
    return {"git_commit": commit or None, "git_dirty": dirty}
