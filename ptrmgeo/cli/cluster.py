"""``ptrmgeo cluster``: start or reach the Dask deployment, show it, warm it, test it."""

from __future__ import annotations

import argparse

from ptrmgeo.parallel import add_cluster_arguments


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``cluster`` subcommand."""
    p = subparsers.add_parser(
        "cluster",
        help="check a Dask deployment: show its workers, warm numba, run a test sum",
        description="Start (or connect to) the deployment the compute options describe, as "
                    "every computing command would; print its workers, compile a small numba "
                    "function on each, and sum an N x N array of ones on it. With --dry-run, "
                    "print the batch job script (slurm/pbs) or what would be started.",
    )
    add_cluster_arguments(p)
    p.add_argument("--test-size", type=int, default=2048, metavar="N",
                   help="side of the N x N test array summed on the cluster; 0 skips it "
                        "(default 2048)")
    p.add_argument("--wait-workers", type=float, default=120.0, metavar="SECONDS",
                   help="how long to wait for a first worker of a batch cluster (default 120)")
    p.set_defaults(func=handler)


def _numba_probe() -> int:
    """Compile and run a tiny nogil numba function; returns 2."""
    import numba

    add_one = numba.njit(nogil=True)(lambda a: a + 1)
    return int(add_one(1))


def _warm_kernels(client: object) -> str:
    """Compile the geomorphon kernels on every worker; a one-line report."""
    from ptrmgeo import parallel

    try:
        import ptrmgeo.geomorphon.api  # noqa: F401
    except ImportError as exc:
        return f"geomorphon kernels not available here ({exc})"
    seconds = parallel.warm_workers(client, parallel.warm_geomorphons)
    slowest = max(seconds.values(), default=0.0)
    return (f"geomorphon kernels ready on {len(seconds)} worker(s) "
            f"(slowest warm-up {slowest:.2f} s)")


def _describe_client(client: object, dashboard: bool = True) -> str:
    info = client.scheduler_info()  # type: ignore[attr-defined]
    workers = info.get("workers", {})
    threads = sum(int(w.get("nthreads", 0)) for w in workers.values())
    memory = sum(int(w.get("memory_limit", 0) or 0) for w in workers.values())
    from dask.utils import format_bytes

    return (f"scheduler {client.scheduler.address}\n"  # type: ignore[attr-defined]
            f"dashboard {client.dashboard_link if dashboard else 'off'}\n"  # type: ignore[attr-defined]
            f"workers   {len(workers)} ({threads} threads, {format_bytes(memory)} memory limit)")


def handler(args: argparse.Namespace) -> int:
    """Run the check; exit code 0 when the test sum is right."""
    import dask.array as da

    from ptrmgeo import parallel
    from ptrmgeo.errors import ParameterError, PtrmgeoError

    if args.test_size < 0:
        raise ParameterError(f"--test-size must be 0 or more, got {args.test_size}")
    if (code := parallel.dry_run(args)) is not None:
        return code
    options = parallel.ClusterOptions.from_any(args)
    with parallel.compute_context(options) as client:
        if client is None:
            print(parallel.describe(options).replace("would compute", "computing"))
        else:
            if not client.scheduler_info().get("workers"):
                try:
                    client.wait_for_workers(1, timeout=args.wait_workers)
                except TimeoutError as exc:
                    raise PtrmgeoError(
                        f"no Dask worker joined within {args.wait_workers:g} s "
                        "(batch jobs still queued?); see the dashboard or your queue"
                    ) from exc
            # a LocalCluster has no dashboard unless --dashboard-address asks for one
            local = not args.scheduler and args.cluster in (None, "local")
            shown = not local or args.dashboard_address is not None
            print(_describe_client(client, dashboard=shown))
        warmed = parallel.warm_workers(client, _numba_probe, future_workers=False)
        bad = [w for w, value in warmed.items() if value != 2]
        print(f"numba     compiled and ran on {len(warmed) - len(bad)}/{len(warmed)} worker(s)")
        if bad:
            return 1
        print(f"kernels   {_warm_kernels(client)}")
        n = args.test_size
        if n:
            ones = da.ones((n, n), chunks=max(1, -(-n // 4)), dtype="float32")
            with parallel.Timer() as timer:
                total = parallel.run_with_progress(
                    ones.sum(dtype="float64"), description="test sum", client=client,
                    show=options.progress, cells=n * n)
            ok = int(total) == n * n
            print(f"test sum  {'ok' if ok else 'WRONG'}: {timer.summary(n * n)}")
            if not ok:
                return 1
    return 0
