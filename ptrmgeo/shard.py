"""Shares of a batch for job arrays: ``--shard K/N``, a deterministic split balanced by size.

Task K of N (K = 1..N) of a job array does its share of the work: the DEMs of a catalog
(``ptrmgeo score``) or the regions of a Zarr store (``ptrmgeo map``, ``ptrmgeo
geomorphons``). Every task computes the same split from the same inputs, so the shares
never overlap and together cover everything; a run without ``--shard`` afterwards finds
the work done and does only what is missing.

K counts from 1 (``1/3``, ``2/3``, ``3/3``), as arrays numbered ``sbatch --array=1-N`` /
``qsub -J 1-N`` give their task ids (``$SLURM_ARRAY_TASK_ID``, ``$PBS_ARRAY_INDEX``), so a
failed task can be submitted again alone (``sbatch --array=2 job.sh``) and does the same
share. K = 0 is refused with that advice: an array numbered from 0 passes
``$((SLURM_ARRAY_TASK_ID + 1))/N``. Give N itself rather than ``$SLURM_ARRAY_TASK_COUNT``
where tasks may be resubmitted alone (the count is then 1).

This module imports only the standard library.
"""

from __future__ import annotations

import argparse
import re
from collections.abc import Sequence
from dataclasses import dataclass

from ptrmgeo.errors import ParameterError

_FORM = re.compile(r"^\s*(\d+)\s*/\s*(\d+)\s*$")


@dataclass(frozen=True)
class Shard:
    """Task ``index`` (1-based) of ``count``."""

    index: int
    count: int

    def __post_init__(self) -> None:
        if self.count < 1:
            raise ParameterError(f"--shard {self}: N must be at least 1")
        if not 1 <= self.index <= self.count:
            raise ParameterError(f"--shard {self}: K must be within 1..{self.count}")

    def __str__(self) -> str:
        return f"{self.index}/{self.count}"

    @property
    def tag(self) -> str:
        """A file-name part naming this shard, e.g. ``shard-002-of-003``."""
        width = max(3, len(str(self.count)))
        return f"shard-{self.index:0{width}d}-of-{self.count:0{width}d}"

    def select(self, sizes: Sequence[float]) -> list[int]:
        """Indices (ascending) of the items of this shard; see :func:`split`."""
        return split(sizes, self.count)[self.index - 1]


def parse_shard(text: str) -> Shard:
    """``"K/N"`` as a :class:`Shard` (K = 1..N).

    >>> parse_shard("2/3")
    Shard(index=2, count=3)
    """
    m = _FORM.match(str(text))
    if not m:
        raise ParameterError(
            f"--shard {text!r}: expected K/N, e.g. 2/3 or "
            "$SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT (an unset variable gives an "
            "empty K or N)")
    k, n = int(m.group(1)), int(m.group(2))
    if k == 0:
        raise ParameterError(
            f"--shard {text}: K counts from 1 (1..{n}); number the array from 1 "
            f"(sbatch --array=1-{n}, qsub -J 1-{n}), or pass "
            f"$((SLURM_ARRAY_TASK_ID + 1))/{n} for an array from 0")
    return Shard(k, n)


def shard_arg(text: str) -> Shard:
    """argparse ``type=`` for ``--shard``."""
    try:
        return parse_shard(text)
    except ParameterError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_shard_argument(parser: argparse.ArgumentParser, what: str) -> None:
    """Add ``--shard K/N`` to a command whose work is ``what`` (e.g. "DEMs")."""
    parser.add_argument(
        "--shard", type=shard_arg, default=None, metavar="K/N",
        help=f"do only share K of N of the {what} (K = 1..N: a job array's task id, "
             "$SLURM_ARRAY_TASK_ID/N with sbatch --array=1-N, $PBS_ARRAY_INDEX/N with "
             "qsub -J 1-N); every share writes into the same output, and a run without "
             "--shard afterwards does only what is missing (docs/cluster.md)")


def split(sizes: Sequence[float], count: int) -> list[list[int]]:
    """``count`` shares of the items, balanced by ``sizes``; each share ascending.

    Contiguous runs of items (so that a share of a store's regions is one band of rows):
    share j ends where the running total of sizes first reaches ``(j + 1) / count`` of the
    whole. Deterministic: the same sizes give the same shares on every task.

    >>> split([1, 1, 1, 1, 1, 1], 3)
    [[0, 1], [2, 3], [4, 5]]
    >>> split([4, 1, 1, 1, 1], 2)
    [[0], [1, 2, 3, 4]]
    """
    if count < 1:
        raise ParameterError(f"cannot split into {count} shares")
    weights = [max(0.0, float(s)) for s in sizes]
    total = sum(weights)
    if total <= 0:
        weights, total = [1.0] * len(weights), float(len(weights))
    shares: list[list[int]] = [[] for _ in range(count)]
    running = 0.0
    for i, w in enumerate(weights):
        centre = running + w / 2  # an item belongs where most of it lies
        shares[min(count - 1, int(centre / total * count))].append(i)
        running += w
    return shares
