"""Another commit of this repository, checked out once for the benchmarks that compare trees.

:func:`checkout` keeps one detached ``git worktree`` per commit at
``~/.cache/buccalmass/bench/<sha[:12]>`` and reuses it: numba keys its cache files by the source
file's path, so a tree checked out at the same place each run keeps its compiled code valid
(a new folder per run would compile the reference again, unseen, inside the first timed run).
"""

from __future__ import annotations

import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def checkout(ref: str) -> tuple[str, Path]:
    """(full sha, tree folder) of ``ref`` (``"merge-base"``: the merge base of HEAD and main).

    Parameters
    ----------
    ref : str
        A git ref of this repository.

    Returns
    -------
    sha : str
        The commit.
    tree : pathlib.Path
        Its checkout (made on the first call for this commit, reused afterwards).
    """
    git = ["git", "-C", str(ROOT)]
    if ref == "merge-base":
        ref = subprocess.run(git + ["merge-base", "HEAD", "main"], capture_output=True, text=True, check=True).stdout.strip()
    sha = subprocess.run(git + ["rev-parse", ref], capture_output=True, text=True, check=True).stdout.strip()
    where = Path.home() / ".cache" / "buccalmass" / "bench" / sha[:12]
    if not where.is_dir():
        subprocess.run(git + ["worktree", "add", "--detach", str(where), sha], capture_output=True, check=True)
    return sha, where
