"""The command-line options that choose where dask work runs, as one value.

:func:`add_cluster_arguments` adds them to a parser; :class:`ClusterOptions` holds them,
checked. This module imports only the standard library at import time, so CLI modules
can call :func:`add_cluster_arguments` without making ``ptrmgeo --help`` slow.
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

from ptrmgeo.errors import ParameterError

#: values of ``--cluster``
CLUSTER_KINDS: tuple[str, ...] = ("local", "none", "slurm", "pbs", "allocation")
#: seconds to wait for an existing scheduler before giving up
DEFAULT_CONNECT_TIMEOUT: float = 5.0
#: smallest --memory-limit accepted: a worker under it pauses at once and work hangs
MIN_WORKER_MEMORY: int = 256 * 2**20


@dataclass(frozen=True)
class ClusterOptions:
    """How to deploy dask; the fields mirror the options of :func:`add_cluster_arguments`.

    ``workers`` is the number of workers (local) or of batch jobs (slurm/pbs, one worker
    each when ``threads_per_worker`` is given). ``memory_limit`` is per worker (local) or
    per job (slurm/pbs), in dask's byte notation ("4GB", "16GiB"). ``connect_timeout`` is
    in seconds.
    """

    scheduler: str | None = None
    cluster: str = "local"
    workers: int | None = None
    threads_per_worker: int | None = None
    memory_limit: str | None = None
    dry_run: bool = False
    performance_report: str | None = None
    progress: bool = True
    dashboard_address: str | None = None
    connect_timeout: float = DEFAULT_CONNECT_TIMEOUT

    def __post_init__(self) -> None:
        _validate(self)

    @classmethod
    def from_any(cls, obj: ClusterOptions | argparse.Namespace | Mapping[str, Any] | None
                 = None, **overrides: Any) -> ClusterOptions:
        """Options from parsed arguments, a mapping, another ClusterOptions or defaults.

        Unknown names in a Namespace or mapping are ignored (a command's own options).
        A ``None`` value means "not given" and keeps the default.
        """
        given_overrides = {k: v for k, v in overrides.items() if v is not None}
        if isinstance(obj, ClusterOptions):
            return replace(obj, **given_overrides) if given_overrides else obj
        if obj is None:
            given: Mapping[str, Any] = {}
        elif isinstance(obj, argparse.Namespace):
            given = vars(obj)
        elif isinstance(obj, Mapping):
            given = obj
        else:
            raise TypeError(f"cluster options must be a Namespace or mapping, not {type(obj)}")
        names = {f.name for f in fields(cls)}
        values = {k: v for k, v in given.items() if k in names and v is not None}
        if "no_progress" in given and given["no_progress"] is not None:
            values["progress"] = not given["no_progress"]
        values.update(given_overrides)
        return cls(**values)

    @property
    def kind(self) -> str:
        """The deployment: ``scheduler`` for an existing one, else the cluster kind."""
        return "scheduler" if self.scheduler else self.cluster


def _validate(o: ClusterOptions) -> None:
    if o.cluster not in CLUSTER_KINDS:
        raise ParameterError(
            f"unknown cluster kind {o.cluster!r}; choose one of {', '.join(CLUSTER_KINDS)}"
        )
    if o.scheduler is not None and not str(o.scheduler).strip():
        raise ParameterError("--scheduler needs an address such as tcp://host:8786")
    if o.scheduler and o.cluster != "local":
        raise ParameterError(
            f"--scheduler and --cluster {o.cluster} exclude each other: "
            "either connect to a running scheduler or start a cluster"
        )
    if o.workers is not None and o.workers < 1:
        raise ParameterError(f"--workers must be at least 1, got {o.workers}")
    if o.threads_per_worker is not None and o.threads_per_worker < 1:
        raise ParameterError(f"--threads-per-worker must be at least 1, got {o.threads_per_worker}")
    if o.memory_limit is not None:
        _parse_memory(o.memory_limit)
    if not o.connect_timeout > 0:
        raise ParameterError(f"connect timeout must be positive seconds, got {o.connect_timeout}")
    if o.performance_report is not None:
        if o.cluster == "none" and not o.scheduler:
            raise ParameterError(
                "--performance-report needs a distributed scheduler; it does not work with "
                "--cluster none"
            )
        parent = Path(o.performance_report).expanduser().resolve().parent
        if not parent.is_dir():
            raise ParameterError(
                f"--performance-report {o.performance_report}: folder {parent} does not exist"
            )


def _parse_memory(text: str) -> int:
    """Bytes in ``text`` ("4GB", "16GiB", "2e9"); ParameterError if it is not a size."""
    from dask.utils import parse_bytes

    try:
        value = int(parse_bytes(text))
    except (ValueError, TypeError) as exc:
        raise ParameterError(
            f"--memory-limit {text!r} is not a memory size (examples: 4GB, 16GiB)"
        ) from exc
    if value < MIN_WORKER_MEMORY:
        raise ParameterError(
            f"--memory-limit {text!r} is too small for a Dask worker (at least 256MiB); "
            "a worker over its limit pauses and the work never finishes"
        )
    return value


def add_cluster_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options that choose where dask work runs (one argument group)."""
    g = parser.add_argument_group(
        "compute", "where the work runs (see docs/cluster.md); default: threads on this machine"
    )
    g.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="connect to a running Dask scheduler (tcp://host:8786) or a scheduler "
                        "JSON file instead of starting a cluster")
    g.add_argument("--cluster", choices=CLUSTER_KINDS, default=None,
                   help="local: a LocalCluster of threads (default); none: dask's threaded "
                        "scheduler, no dashboard; slurm/pbs: batch jobs via dask-jobqueue "
                        "using your jobqueue config; allocation: inside a batch job, "
                        "workers on its tasks (srun / pbsdsh)")
    g.add_argument("--workers", type=int, metavar="N", default=None,
                   help="local: workers (default 1); slurm/pbs: jobs to submit (default 1)")
    g.add_argument("--threads-per-worker", type=int, metavar="N", default=None,
                   help="threads per worker (local default: all cores); slurm/pbs: cores per "
                        "job, one worker process per job")
    g.add_argument("--memory-limit", metavar="SIZE", default=None,
                   help="memory per worker (local) or per job (slurm/pbs), e.g. 16GB")
    g.add_argument("--dashboard-address", metavar="ADDR", default=None,
                   help="where the Dask dashboard listens, e.g. :8787 (local: off unless "
                        "given; batch: the jobqueue default unless given)")
    g.add_argument("--connect-timeout", type=float, metavar="SECONDS", default=None,
                   help=f"give up on --scheduler after this long (default "
                        f"{DEFAULT_CONNECT_TIMEOUT:g} s)")
    g.add_argument("--dry-run", action="store_true", default=None,
                   help="print the job script dask-jobqueue would submit (or what would be "
                        "started) and exit without computing")
    g.add_argument("--performance-report", metavar="FILE.html", default=None,
                   help="write Dask's HTML performance report of the run to FILE.html")
    g.add_argument("--no-progress", action="store_true", default=None,
                   help="no progress bar (the summary line is still logged)")


def cluster_requested(given: argparse.Namespace | Mapping[str, Any]) -> bool:
    """Whether any option that picks a deployment was given (``--scheduler``,
    ``--cluster``, ``--workers``); without one, ``score`` and ``map`` keep to this process.

    >>> cluster_requested({"workers": 2}), cluster_requested({"cluster": None})
    (True, False)
    """
    values = vars(given) if isinstance(given, argparse.Namespace) else given
    return bool(values.get("scheduler") or values.get("cluster") or values.get("workers"))
