"""Ready-to-edit batch job scripts for ``ptrmgeo jobscript slurm|pbs {array,allocation}``.

Two ways a scheduled job is written:

- ``array``: N tasks, each running the command on its share (``--shard K/N``, K taken
  from the task's id: ``$SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT``, ``$PBS_ARRAY_INDEX``),
  all into the same output; a last run without ``--shard`` (or a resubmission) does what
  a failed task left.
- ``allocation``: one job of N tasks; the command runs in the batch step with
  ``--cluster allocation`` (:mod:`ptrmgeo.parallel.allocation`): the scheduler there, a Dask worker
  on each task.

The script sets the environment the submitting shell had (this Python, its virtual
environment, ``PYTHONPATH``) and goes to the folder it was made
in, so it also runs from cron. Edit the directives for your site.
"""

from __future__ import annotations

import os
import shlex
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from ptrmgeo.errors import ParameterError

SYSTEMS = ("slurm", "pbs")
KINDS = ("array", "allocation")
#: commands whose work can be split with --shard
SHARDABLE = ("score", "map", "geomorphons")
#: commands that take the compute options
COMPUTING = ("score", "map", "geomorphons", "cluster")


@dataclass(frozen=True)
class JobSpec:
    """What to ask the batch system for. ``memory`` is per task (dask byte notation)."""

    tasks: int = 4
    cpus: int = 1
    memory: str = "4GB"
    walltime: str = "04:00:00"
    name: str = "ptrmgeo"
    queue: str | None = None
    account: str | None = None
    max_running: int | None = None  #: array: at most this many tasks at once


def _megabytes(memory: str) -> int:
    from dask.utils import parse_bytes

    try:
        return max(1, int(parse_bytes(memory)) // 2**20)
    except (ValueError, TypeError) as exc:
        raise ParameterError(f"--mem {memory!r} is not a memory size (examples: 4GB, "
                             "16GiB)") from exc


def _command(command: Sequence[str], kind: str, system: str) -> list[str]:
    words = list(command)
    if words and Path(words[0]).name == "ptrmgeo":
        words = words[1:]
    if not words:
        raise ParameterError("jobscript: give the ptrmgeo command after --, e.g. "
                             "-- map 'tiles/*.hgt' alps.zarr")
    sub = words[0]
    if kind == "array":
        if sub not in SHARDABLE:
            raise ParameterError(f"jobscript array: {sub!r} cannot be split into shares; "
                                 f"an array runs one of {', '.join(SHARDABLE)}")
        if "--shard" in words:
            raise ParameterError("jobscript array: the script adds --shard itself; leave "
                                 "it out of the command")
    else:
        if sub not in COMPUTING:
            raise ParameterError(f"jobscript allocation: {sub!r} takes no compute options; "
                                 f"an allocation runs one of {', '.join(COMPUTING)}")
        if any(w == "--cluster" or w.startswith("--cluster=") for w in words) or \
                "--scheduler" in words:
            raise ParameterError("jobscript allocation: the script adds --cluster "
                                 "allocation itself; leave --cluster out of the command")
    return words


def batch_script(system: str, kind: str, command: Sequence[str],
                 spec: JobSpec | None = None, *, workdir: str | os.PathLike | None = None,
                 python: str | None = None) -> str:
    """The job script text: directives, environment, the command.

    Examples
    --------
    >>> text = batch_script("slurm", "array", ["map", "dem.tif", "out.zarr"],
    ...                     JobSpec(tasks=3), workdir="/data", python="/usr/bin/python3")
    >>> "#SBATCH --array=1-3" in text and '--shard "$SLURM_ARRAY_TASK_ID/3"' in text
    True
    """
    if system not in SYSTEMS:
        raise ParameterError(f"jobscript: unknown batch system {system!r}; choose slurm or pbs")
    if kind not in KINDS:
        raise ParameterError(f"jobscript: unknown kind {kind!r}; choose array or allocation")
    spec = spec or JobSpec()
    if spec.tasks < 1 or spec.cpus < 1:
        raise ParameterError("jobscript: --tasks and --cpus-per-task must be at least 1")
    words = _command(command, kind, system)
    mb = _megabytes(spec.memory)
    run = [python or sys.executable, "-m", "ptrmgeo", *words]
    quoted = shlex.join(run)
    if kind == "array":
        index = "$SLURM_ARRAY_TASK_ID" if system == "slurm" else "$PBS_ARRAY_INDEX"
        quoted += f' --shard "{index}/{spec.tasks}"'
    else:
        quoted += " --cluster allocation"
    lines = ["#!/bin/bash"]
    if system == "slurm":
        d = [f"--job-name={spec.name}", f"--time={spec.walltime}"]
        if kind == "array":
            limit = f"%{spec.max_running}" if spec.max_running else ""
            d += [f"--array=1-{spec.tasks}{limit}", "--ntasks=1",
                  f"--cpus-per-task={spec.cpus}", f"--mem={mb}M",
                  f"--output={spec.name}-%A_%a.out"]
        else:
            d += [f"--ntasks={spec.tasks}", f"--cpus-per-task={spec.cpus}",
                  f"--mem-per-cpu={max(1, mb // spec.cpus)}M", f"--output={spec.name}-%j.out"]
        if spec.queue:
            d.append(f"--partition={spec.queue}")
        if spec.account:
            d.append(f"--account={spec.account}")
        lines += [f"#SBATCH {x}" for x in d]
    else:
        d = [f"-N {spec.name}", f"-l walltime={spec.walltime}", "-j oe"]
        if kind == "array":
            d += [f"-J 1-{spec.tasks}", f"-l select=1:ncpus={spec.cpus}:mem={mb}mb"]
        else:
            d += [f"-l select={spec.tasks}:ncpus={spec.cpus}:mem={mb}mb",
                  "-l place=scatter"]
        if spec.queue:
            d.append(f"-q {spec.queue}")
        if spec.account:
            d.append(f"-A {spec.account}")
        lines += [f"#PBS {x}" for x in d]
    folder = str(Path(workdir or os.getcwd()).resolve())
    lines += [
        "set -euo pipefail",
        "",
        "# environment: the shell that made this script; edit for your site (module load ...)",
    ]
    venv = os.environ.get("VIRTUAL_ENV")
    if venv:
        lines.append(f"source {shlex.quote(venv)}/bin/activate")
    if os.environ.get("PYTHONPATH"):
        lines.append(f"export PYTHONPATH={shlex.quote(os.environ['PYTHONPATH'])}")
    lines += [
        "# numba caches compiled kernels beside ptrmgeo's sources; where those are read-only:",
        '# export NUMBA_CACHE_DIR="$HOME/.cache/ptrmgeo-numba"',
        f"cd {shlex.quote(folder)}",
        "",
    ]
    if kind == "array":
        lines.append(f"# task K of {spec.tasks} does share K; every task writes into the same "
                     "output, and a run without --shard afterwards does what is missing")
    else:
        lines.append(f"# the scheduler runs here, a Dask worker on each of the {spec.tasks} "
                     "task(s); they end with the command, also on error or cancel")
    lines.append(quoted)
    return "\n".join(lines) + "\n"
