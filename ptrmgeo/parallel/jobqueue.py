"""Batch clusters through dask-jobqueue (``--cluster slurm`` / ``pbs``) and their job script.

Only the options the user gave are passed on; everything else comes from their
``jobqueue`` dask config. :func:`job_script` builds the script the cluster would submit
without starting a scheduler; :func:`start` starts the cluster.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
from collections.abc import Callable, Mapping
from typing import Any

from ptrmgeo.errors import ParameterError, PtrmgeoError
from ptrmgeo.io.storage import job_script_lines
from ptrmgeo.parallel.options import ClusterOptions

log = logging.getLogger(__name__)

#: cluster kinds served by dask-jobqueue, with the class that deploys them
JOBQUEUE_CLASSES: dict[str, str] = {"slurm": "SLURMCluster", "pbs": "PBSCluster"}
#: scheduler address dask-jobqueue shows in a job script before a scheduler exists
PLACEHOLDER_ADDRESS = "tcp://<insert-scheduler-address-here>:8786"


def _jobqueue_class(kind: str) -> type:
    try:
        import dask_jobqueue
    except ImportError as exc:
        raise PtrmgeoError(
            f"--cluster {kind} needs the dask-jobqueue package, which is not installed "
            "(pip install dask-jobqueue)"
        ) from exc
    return getattr(dask_jobqueue, JOBQUEUE_CLASSES[kind])


def _jobqueue_kwargs(o: ClusterOptions) -> dict[str, Any]:
    """Only what the user gave; everything else comes from their jobqueue config."""
    kwargs: dict[str, Any] = {}
    if o.threads_per_worker is not None:
        kwargs["cores"] = o.threads_per_worker
        kwargs["processes"] = 1
    if o.memory_limit is not None:
        kwargs["memory"] = o.memory_limit
    exports = job_script_lines()  # object-storage settings, secrets left out (see there)
    if exports:
        import dask

        prologue = dask.config.get(f"jobqueue.{o.kind}.job-script-prologue", None) or []
        kwargs["job_script_prologue"] = [*prologue, *exports]
    return kwargs


def _jobqueue_error(kind: str, exc: Exception) -> PtrmgeoError:
    text = str(exc)
    if "cores and memory" in text:
        return ParameterError(
            f"--cluster {kind}: each job needs cores and memory; pass --threads-per-worker and "
            f"--memory-limit, or set jobqueue.{kind}.cores and jobqueue.{kind}.memory in "
            "~/.config/dask/jobqueue.yaml"
        )
    return ParameterError(f"--cluster {kind}: dask-jobqueue rejected the settings: {text}")


def job_script(options: ClusterOptions | argparse.Namespace | Mapping[str, Any]) -> str:
    """The batch script dask-jobqueue would submit for each job (slurm/pbs only).

    Built by the cluster's own job class from the user's jobqueue config plus the options
    given, exactly as ``cluster.job_script()`` builds it, but without starting a scheduler:
    the scheduler address in it is dask-jobqueue's placeholder.
    """
    o = ClusterOptions.from_any(options)
    if o.kind not in JOBQUEUE_CLASSES:
        raise ParameterError(f"a job script exists only for --cluster slurm or pbs, not {o.kind}")
    return str(_make_job(o).job_script())


def _make_job(o: ClusterOptions) -> Any:
    """The jobqueue Job the cluster would submit, built without starting a scheduler."""
    cls = _jobqueue_class(o.kind)
    try:
        return cls.job_cls(PLACEHOLDER_ADDRESS, name="dummy-name", **_jobqueue_kwargs(o))
    except (ValueError, TypeError) as exc:
        raise _jobqueue_error(o.kind, exc) from exc


def _check_submit_command(o: ClusterOptions, job: Any) -> None:
    """PtrmgeoError unless the batch system's submit command is on PATH."""
    import shlex
    import shutil

    command = shlex.split(str(job.submit_command))[0]
    if shutil.which(command) is None:
        raise PtrmgeoError(
            f"--cluster {o.kind}: the batch submit command {command!r} is not on PATH; run "
            "this on a login node of the cluster (add --dry-run to see the job script)"
        )


def start(o: ClusterOptions, stack: contextlib.ExitStack,
          close: Callable[[Any, str], None]) -> Any:
    """Start the batch cluster and ask for its jobs; ``close`` is registered on ``stack``."""
    cls = _jobqueue_class(o.kind)
    _check_submit_command(o, _make_job(o))
    kwargs = _jobqueue_kwargs(o)
    if o.dashboard_address is not None:
        kwargs["scheduler_options"] = {"dashboard_address": o.dashboard_address}
    try:
        cluster = cls(**kwargs)
    except (ValueError, TypeError) as exc:
        raise _jobqueue_error(o.kind, exc) from exc
    except (RuntimeError, OSError) as exc:
        raise PtrmgeoError(f"could not start the {JOBQUEUE_CLASSES[o.kind]} scheduler "
                           f"here: {exc}") from exc
    stack.callback(close, cluster, "cluster")
    jobs = o.workers or 1
    cluster.scale(jobs=jobs)
    log.info("%s: asked for %d job(s); work starts as workers join (dashboard %s)",
             JOBQUEUE_CLASSES[o.kind], jobs, cluster.dashboard_link)
    return cluster
