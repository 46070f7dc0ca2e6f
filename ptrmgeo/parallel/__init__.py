"""Where dask work runs: Dask's own deployments.

One set of command-line options (:func:`add_cluster_arguments`) picks a deployment;
:func:`compute_context` starts it and yields a :class:`distributed.Client` (or ``None`` for
dask's threaded scheduler), closing everything on exit. Modules:

- ``options``: :class:`ClusterOptions` and :func:`add_cluster_arguments`;
- ``deployment``: :func:`compute_context`, :func:`describe`, :func:`dry_run`;
- ``jobqueue``: dask-jobqueue batch clusters and :func:`job_script`;
- ``allocation``: workers on the tasks of the batch job this runs in;
- ``warmup``: :func:`warm_workers`, :func:`warm_geomorphons` (numba compilation);

and :mod:`ptrmgeo.progress` (:func:`run_with_progress`, :class:`Timer`) times the work.

Deployments (nothing here schedules tasks itself):

- ``local`` (default): a :class:`distributed.LocalCluster` with threads, not processes
  (``processes=False``), because the numba kernels release the GIL; one worker with as
  many threads as this machine gives the process.
- ``none``: no cluster at all; dask's threaded scheduler in this process.
- ``--scheduler ADDRESS``: a ``Client`` on a running scheduler (or a scheduler JSON file).
- ``slurm`` / ``pbs``: dask-jobqueue's ``SLURMCluster`` / ``PBSCluster``, configured from
  the user's ``jobqueue`` dask config; only the options the user gave are passed on.
- ``allocation``: inside a batch job, the scheduler in this process and one ``dask
  worker`` per task of the allocation (``srun`` / ``pbsdsh``): :mod:`ptrmgeo.parallel.allocation`.

The names below are this package's public API, each loaded from its module when first
used, so that ``from ptrmgeo.parallel.options import add_cluster_arguments`` (the CLI's
``--help``) imports no dask.
"""

from __future__ import annotations

from ptrmgeo._lazy import lazy_attributes

#: public name -> module that defines it
_PUBLIC: dict[str, str] = {
    "CLUSTER_KINDS": "ptrmgeo.parallel.options",
    "ClusterOptions": "ptrmgeo.parallel.options",
    "add_cluster_arguments": "ptrmgeo.parallel.options",
    "compute_context": "ptrmgeo.parallel.deployment",
    "describe": "ptrmgeo.parallel.deployment",
    "dry_run": "ptrmgeo.parallel.deployment",
    "JOBQUEUE_CLASSES": "ptrmgeo.parallel.jobqueue",
    "PLACEHOLDER_ADDRESS": "ptrmgeo.parallel.jobqueue",
    "job_script": "ptrmgeo.parallel.jobqueue",
    "warm_geomorphons": "ptrmgeo.parallel.warmup",
    "warm_workers": "ptrmgeo.parallel.warmup",
    "Timer": "ptrmgeo.progress",
    "run_with_progress": "ptrmgeo.progress",
    "throughput_summary": "ptrmgeo.progress",
}

__all__ = sorted(_PUBLIC)


__getattr__, __dir__ = lazy_attributes(__name__, _PUBLIC, _PUBLIC)
