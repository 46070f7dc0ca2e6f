"""``ptrmgeo jobscript slurm|pbs {array,allocation} -- COMMAND...``: print a job script."""

from __future__ import annotations

import argparse
from typing import Any


def register(subparsers: Any) -> None:
    """Add the ``jobscript`` subcommand."""
    p = subparsers.add_parser(
        "jobscript", usage="ptrmgeo jobscript {slurm,pbs} {array,allocation} [options] -- "
                           "COMMAND...",
        help="print a ready batch job script (Slurm/PBS job array or one allocation) that "
             "runs a ptrmgeo command",
        description="Print a job script to edit and submit (sbatch / qsub): directives, the "
                    "environment of this shell, and the command. 'array': N tasks, task K "
                    "runs the command with --shard K/N into the same output. 'allocation': "
                    "one job of N tasks, the command with --cluster allocation (scheduler in "
                    "the batch step, a Dask worker per task). See docs/cluster.md.",
        epilog="example: ptrmgeo jobscript slurm array --tasks 8 -- map 'tiles/*.hgt' "
               "alps.zarr > alps.sh && sbatch alps.sh",
    )
    p.add_argument("system", choices=("slurm", "pbs"), help="the batch system")
    p.add_argument("kind", choices=("array", "allocation"), help="job array or one allocation")
    p.add_argument("--tasks", type=int, default=4, metavar="N",
                   help="array: tasks (shares); allocation: tasks (Dask workers) (default 4)")
    p.add_argument("--cpus-per-task", type=int, default=1, metavar="C",
                   help="cores per task (default 1)")
    p.add_argument("--mem", default="4GB", metavar="SIZE", help="memory per task (default 4GB)")
    p.add_argument("--time", default="04:00:00", metavar="HH:MM:SS",
                   help="walltime (default 04:00:00)")
    p.add_argument("--job-name", default="ptrmgeo", help="job name (default ptrmgeo)")
    p.add_argument("--queue", default=None, help="partition (Slurm) or queue (PBS)")
    p.add_argument("--account", default=None, help="account to charge")
    p.add_argument("--max-running", type=int, default=None, metavar="M",
                   help="array: at most M tasks at once (Slurm's %%M)")
    p.set_defaults(words=[])
    p.set_defaults(func=handler)


def handler(args: argparse.Namespace) -> int:
    """Print the script; exit code 0."""
    from ptrmgeo.batchscript import JobSpec, batch_script

    command = list(args.words)
    spec = JobSpec(tasks=args.tasks, cpus=args.cpus_per_task, memory=args.mem,
                   walltime=args.time, name=args.job_name, queue=args.queue,
                   account=args.account, max_running=args.max_running)
    print(batch_script(args.system, args.kind, command, spec), end="")
    return 0
