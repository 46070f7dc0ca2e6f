"""An earlier commit checked out beside the working tree, for side-by-side benchmarks."""

from __future__ import annotations

import contextlib
import subprocess
import tempfile
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def short_rev(rev: str) -> str:
    """``git rev-parse --short rev`` in this repository."""
    return subprocess.run(["git", "rev-parse", "--short", rev], cwd=ROOT, capture_output=True,
                          text=True, check=True).stdout.strip()


def tree_is_dirty(path: str = "ptrmgeo") -> bool:
    """Whether ``path`` has uncommitted changes (then "now" is not HEAD)."""
    return subprocess.run(["git", "status", "--porcelain", path], cwd=ROOT,
                          capture_output=True, text=True, check=True).stdout.strip() != ""


@contextlib.contextmanager
def base_worktree(rev: str) -> Iterator[Path]:
    """A temporary detached git worktree of ``rev`` (removed afterwards); put it first on
    ``PYTHONPATH`` to import that commit's ``ptrmgeo``."""
    with tempfile.TemporaryDirectory() as d:
        wt = Path(d) / "base"
        subprocess.run(["git", "worktree", "add", "--detach", "-q", str(wt), short_rev(rev)],
                       cwd=ROOT, check=True)
        try:
            yield wt
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(wt)], cwd=ROOT,
                           check=False)
