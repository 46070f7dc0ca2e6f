"""Score a catalog of DEMs into a results table: streaming, parallel, resumable.

:func:`score_catalog` is what ``ptrmgeo score`` runs.  Items are read from the catalogs
(CSV / STAC) and DEM paths given; those whose last row in ``out`` is ok are skipped; the
others are scored a few at a time (at most :data:`IN_FLIGHT_PER_WORKER` per worker in
flight, so a 10 000-row catalog never has 10 000 tasks or results in memory) and each row
is persisted as it arrives (:class:`ptrmgeo.io.catalog.ResultsTable`: CSV appended, or a
Parquet journal merged into the final file at the end; a kill loses nothing and a rerun
resumes).  Where DEMs run:

* no cluster options: worker processes, one DEM each at a time (``jobs``; default: one
  per core when at least :data:`PARALLEL_FROM` DEMs are pending, else this process);
* ``cluster=`` (``--cluster``/``--scheduler``/``--workers``): one task per DEM on the Dask
  deployment of :func:`ptrmgeo.parallel.compute_context` (a LocalCluster, a running
  scheduler, SLURM/PBS jobs).

A DEM that cannot be scored gives a row with ``status="error"`` (or ``"out_of_scale"``
for :class:`ptrmgeo.errors.OutOfScaleError`) and the message; the batch goes on.
"""

from __future__ import annotations

import contextlib
import logging
import math
import time
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ptrmgeo.errors import InputError, OutOfScaleError, ParameterError, PtrmgeoError
from ptrmgeo.forms import PAPER_ORDER
from ptrmgeo.io import storage
from ptrmgeo.io.catalog import (
    CatalogItem,
    ResultsTable,
    dataset_parts,
    items_from_args,
    read_results,
)
from ptrmgeo.parallel.deployment import compute_context
from ptrmgeo.params import GeomorphonParams
from ptrmgeo.progress import cpu_count
from ptrmgeo.ptrm.api import geomorphon_params, ptrm
from ptrmgeo.ptrm.defaults import DEFAULT_MODEL
from ptrmgeo.ptrm.model import PTRMModel, feat_col, frac_col
from ptrmgeo.realism.diagnose import diagnose

log = logging.getLogger(__name__)

#: tasks kept in flight per worker thread (enough to hide scheduling latency)
IN_FLIGHT_PER_WORKER = 2
#: pending DEMs from which a catalog is scored by one process per core by default: side
#: by side on 2 cores (small SRTM tiles, loaded machine) two processes were slower for 100
#: DEMs (8.9 / 7.5 against 9.9 / 11.0 DEMs/s: each worker's start-up costs ~4 s) and 1.43x
#: faster for 2000 (10.5 against 7.3 DEMs/s); break-even near 100-150
PARALLEL_FROM = 200
#: seconds between progress lines
PROGRESS_EVERY_S = 10.0


@dataclass(frozen=True)
class CatalogSummary:
    """What :func:`score_catalog` did."""

    out: str
    total: int  #: items in the inputs
    skipped: int  #: already ok in ``out``
    ok: int
    failed: int  #: status "error"
    out_of_scale: int  #: status "out_of_scale"
    seconds: float

    @property
    def dems_per_s(self) -> float:
        """DEMs scored (any status) per second of this run."""
        n = self.ok + self.failed + self.out_of_scale
        return n / self.seconds if self.seconds > 0 else math.inf

    def __str__(self) -> str:
        return (f"{self.ok} scored, {self.failed} failed, {self.out_of_scale} out of scale, "
                f"{self.skipped} already done in {self.seconds:.1f} s "
                f"({self.dems_per_s:.2f} DEMs/s) -> {self.out}")


def columns() -> list[str]:
    """Column order of a results table."""
    return [
        "id", "path", "group", "category", "score",
        *[frac_col(n) for n in PAPER_ORDER], *[feat_col(n) for n in PAPER_ORDER],
        "ptrm", "typicality", "model", "realism", "realism_model", "diagnosis", "input",
        *GeomorphonParams.names(),
        "target_res", "sea_level", "rows", "cols", "n_valid", "valid_fraction",
        "status", "error", "notes", "seconds", "settings",
    ]


def score_one(item: Any, model: Any, options: dict[str, Any]) -> dict[str, Any]:
    """One results row for one catalog item; failures become rows with the reason.

    ``options``: resample, target_res, sea_level (default for items without their own),
    geomorphon (the :class:`~ptrmgeo.params.GeomorphonParams` to run ``model`` at),
    realism model, diagnose.  Runs in this process or on a worker.
    """
    base = {"id": item.id, "path": item.path, "group": item.group,
            "category": item.category, "score": item.score}
    t0 = time.perf_counter()
    sea = item.sea_level if math.isfinite(item.sea_level) else options["sea_level"]
    try:
        res = ptrm(item.path, model=model, resample=options["resample"],
                   target_res=options["target_res"], sea_level=sea,
                   keep_sea=options.get("keep_sea", False), geomorphon=options["geomorphon"])
        row = {**base, **res.to_row(), "status": "ok", "error": ""}
        row.pop("source", None)
        row.pop("prepare", None)
        try:
            row.update(realism_columns(item.path, res, options, sea))
        except PtrmgeoError as exc:  # the main score stands; say why realism is missing
            row.update({"realism": float("nan"), "realism_model": options["realism"].name})
            row["notes"] = " | ".join(x for x in (row.get("notes", ""),
                                                  f"realism not computed: {exc}") if x)
    except OutOfScaleError as exc:
        row = {**base, "model": model.name, "status": "out_of_scale", "error": str(exc)}
    except PtrmgeoError as exc:
        row = {**base, "model": model.name, "status": "error", "error": str(exc)}
    except Exception as exc:  # noqa: BLE001 - one bad DEM must not stop the batch
        row = {**base, "model": model.name, "status": "error",
               "error": f"{type(exc).__name__}: {exc}"}
        log.debug("%s: traceback", item.id, exc_info=True)
    row["seconds"] = round(time.perf_counter() - t0, 3)
    return row


def realism_columns(path: Any, res: Any, options: dict[str, Any],
                    sea: float | None) -> dict[str, Any]:
    """``realism``/``realism_model``/``diagnosis`` of one DEM (empty without a realism model).

    The realism model is evaluated at its own geomorphon parameters and resolution; when
    they match the main model's run (and the main model runs at its own) its fractions
    are reused.
    """
    rmodel = options.get("realism")
    if rmodel is None:
        return {}

    overridden = bool(options.get("overridden"))
    if res.parameters.get("input") == "forms":
        if rmodel.stack or rmodel.terrain:  # needs several settings or the heights
            return {"realism": float("nan"), "realism_model": rmodel.name}
        same = True
    else:
        same_res = (not options["resample"]
                    or res.parameters.get("target_res") == rmodel.resolution)
        same = (not rmodel.stack and not overridden and same_res
                and res.geomorphon == rmodel.geomorphon)
    # the main run counted adjacent pairs only at its own model's arrangement settings
    same = same and all(rmodel.labels[i] in res.adjacency for i in rmodel.arrangement)
    if rmodel.name == res.model and not overridden:  # the main model itself
        fractions, realism = res.model_inputs(), res.score
    elif same:
        fractions = res.model_inputs()
        realism = float(rmodel.score(fractions))
    else:
        rres = ptrm(path, model=rmodel, resample=options["resample"], sea_level=sea,
                    keep_sea=options.get("keep_sea", False))
        fractions, realism = rres.model_inputs(), rres.score
    out: dict[str, Any] = {"realism": realism, "realism_model": rmodel.name}
    if options.get("diagnose"):
        out["diagnosis"] = diagnose(fractions, rmodel).attrs["text"]
    return out


def _local_rows(items: Iterator[Any], model: Any, options: dict[str, Any],
                jobs: int) -> Iterator[dict[str, Any]]:
    """Rows in catalog order from ``jobs`` worker processes (in this process for 1).

    Processes, not threads: :func:`ptrmgeo.ptrm` gathers each DEM's scale notes with
    ``warnings.catch_warnings``, which is process-global (threads lose each other's notes).
    """
    if jobs <= 1:
        for item in items:
            yield score_one(item, model, options)
        return
    import multiprocessing
    from collections import deque
    from concurrent.futures import ProcessPoolExecutor

    context = multiprocessing.get_context("spawn")  # no fork of numba/GDAL/dask threads
    with ProcessPoolExecutor(max_workers=jobs, mp_context=context) as pool:
        running: deque = deque()
        for item in items:
            running.append(pool.submit(score_one, item, model, options))
            if len(running) >= IN_FLIGHT_PER_WORKER * jobs:
                yield running.popleft().result()
        while running:
            yield running.popleft().result()


def _cluster_rows(items: Iterator[Any], model: Any, options: dict[str, Any],
                  client: Any) -> Iterator[dict[str, Any]]:
    """Rows in completion order from Dask tasks, a bounded number in flight."""
    from distributed import as_completed

    threads = sum(int(w.get("nthreads", 1))
                  for w in client.scheduler_info().get("workers", {}).values()) or 1
    limit = IN_FLIGHT_PER_WORKER * threads
    pending = as_completed()
    for item in items:
        pending.add(client.submit(score_one, item, model, options, pure=False,
                                  key=f"score-{item.id}-{time.monotonic_ns()}"))
        if pending.count() >= limit:
            fut = next(pending)
            yield fut.result()
            fut.release()
    for fut in pending:
        yield fut.result()
        fut.release()


#: the part of a results dataset folder written by a run without --shard
UNSHARDED_PART = "part-unsharded.parquet"


def run_settings(model: Any, options: dict[str, Any]) -> str:
    """The settings that make rows of one results table comparable, as sorted JSON.

    Stored in every row (column ``settings``); a resume continues only these.  The
    geomorphon parameters are stored as their differences from the model's (``{}`` when
    it runs at its own, as tables have always stored it).
    """
    import json

    rmodel = options.get("realism")
    return json.dumps({
        "model": model.name, "realism_model": None if rmodel is None else rmodel.name,
        "resample": bool(options["resample"]), "target_res": options["target_res"],
        "sea_level": options["sea_level"], "keep_sea": bool(options.get("keep_sea")),
        "geomorphon": dict(sorted(options["geomorphon"].changes(model.geomorphon).items())),
        "diagnose": bool(options.get("diagnose")),
    }, sort_keys=True, default=str)


def check_settings(table: Any, settings: str, out: Any) -> None:
    """ParameterError where rows of ``table`` were scored with settings other than
    ``settings``, naming what differs (rows from before the column: by their model)."""
    import json

    if table.empty:
        return
    now = json.loads(settings)
    stored = (table["settings"] if "settings" in table.columns
              else table["id"].map(lambda _: "")).fillna("").astype(str)
    differ: dict[str, tuple[Any, Any]] = {}
    count = 0
    for text, k in stored[stored != ""].value_counts().items():
        if text != settings:
            count += int(k)
            for key, value in json.loads(text).items():
                if now.get(key) != value:
                    differ.setdefault(key, (value, now.get(key)))
    if "model" in table.columns:  # rows written before the settings column
        models = table.loc[stored == "", "model"].dropna().astype(str)
        other = models[models != now["model"]]
        if len(other):
            count += len(other)
            differ.setdefault("model", (", ".join(sorted(set(other))), now["model"]))
    if differ:
        what = "; ".join(f"{k}: {a!r} there, {b!r} now" for k, (a, b) in sorted(differ.items()))
        raise ParameterError(
            f"{out}: {count} row(s) there were scored with other settings ({what}); a "
            "resume continues the same settings only. Pass --rescore to score every DEM "
            "again into it (new rows replace the old), or give a new --out")


def results_part(out: Path, shard: Any) -> Path:
    """Where this run's rows go: ``out`` itself, or its part in the dataset folder."""
    dataset = out.suffix.lower() in (".parquet", ".pq") and out.is_dir()
    if shard is None:
        return out / UNSHARDED_PART if dataset else out
    if out.suffix.lower() not in (".parquet", ".pq"):
        raise ParameterError(f"{out}: --shard writes one part of a Parquet dataset per task; "
                             "give --out NAME.parquet")
    if out.is_file():
        raise ParameterError(f"{out}: is a one-file table; --shard writes a dataset folder "
                             "of parts: give a new --out")
    return out / f"part-{shard.tag}.parquet"


def _exists(out: Path) -> bool:
    if out.is_dir():
        return bool(dataset_parts(out))
    journal = out.with_name(out.name + ".journal.jsonl")
    return (out.is_file() and out.stat().st_size > 0) or journal.exists()


def _ok_ids(table: Any) -> set[str]:
    if table.empty or "id" not in table.columns:
        return set()
    return set(table.loc[table["status"].astype(str) == "ok", "id"].astype(str))


def _size(path: Any) -> float:
    """Bytes of a local DEM file (1 when unknown: a URL, a folder): the shard weight."""
    try:
        size = Path(str(path)).stat().st_size
    except (OSError, ValueError):
        return 1.0
    return float(max(1, size))


def _items(inputs: Any) -> list[Any]:
    if isinstance(inputs, str | Path):
        return items_from_args([str(inputs)])
    inputs = list(inputs)
    if inputs and all(isinstance(i, CatalogItem) for i in inputs):
        return inputs
    return items_from_args([str(i) for i in inputs])


def score_catalog(
    inputs: str | Path | Sequence[str | Path] | Iterable[Any],
    out: str | Path,
    *,
    model: Any = None,
    resample: bool = True,
    target_res: float | None = None,
    sea_level: float | None = None,
    keep_sea: bool = False,
    geomorphon: GeomorphonParams | dict[str, Any] | None = None,
    realism: Any = DEFAULT_MODEL,
    diagnose: bool = False,
    rescore: bool = False,
    jobs: int | None = None,
    cluster: Any = None,
    shard: Any = None,
) -> CatalogSummary:
    """Score every DEM of ``inputs`` into the results table ``out`` (.csv or .parquet).

    Parameters
    ----------
    inputs
        Catalog files (.csv, STAC .json), DEM paths, or :class:`~ptrmgeo.io.catalog.CatalogItem`.
    out
        Results table; rows already ok there are skipped unless ``rescore``.
    model
        :class:`~ptrmgeo.ptrm.model.PTRMModel` or its name (default
        :data:`ptrmgeo.ptrm.model.DEFAULT_MODEL`).
    resample, target_res, sea_level, keep_sea
        As :func:`ptrmgeo.ptrm` (a catalog's ``sea_level`` column overrides ``sea_level``).
    geomorphon
        The :class:`~ptrmgeo.params.GeomorphonParams` to run ``model`` at, or a mapping of
        names overriding the model's (default: the model's own); the realism column is
        computed at the realism model's own.
    realism, diagnose
        Model of the ``realism`` column (None: left empty) and the diagnosis column.
    jobs
        Worker processes when ``cluster`` is None (default: one per core for at least
        :data:`PARALLEL_FROM` pending DEMs, else 1: scored in this process).
    cluster
        :class:`ptrmgeo.parallel.ClusterOptions` (or CLI namespace / mapping) to run DEMs
        as Dask tasks instead.
    shard
        :class:`ptrmgeo.shard.Shard`: score only its share of the items (contiguous, split
        by file size) into its own part ``out/part-shard-K-of-N.parquet`` of the Parquet
        dataset folder ``out``. A run without ``shard`` into such a folder scores what no
        part holds yet into ``out/part-unsharded.parquet``.

    Raises
    ------
    ParameterError
        ``out`` holds rows scored with other settings (another model, other parameters)
        and ``rescore`` is not set: a resume continues the same settings only.

    Returns
    -------
    CatalogSummary
        Counts, seconds and DEMs/s (``str()`` gives the one-line summary).

    Examples
    --------
    >>> s = score_catalog("catalogs/sample.csv", "/tmp/scores.parquet",
    ...                   realism=None)  # doctest: +SKIP
    >>> s.ok  # doctest: +SKIP
    12
    """
    mdl = PTRMModel.load(model if model is not None else DEFAULT_MODEL)
    gparams = geomorphon_params(mdl, geomorphon)
    rmodel = None if realism is None or str(realism).lower() == "none" \
        else PTRMModel.load(realism)
    items = _items(inputs)
    n = len(items)
    options = {"resample": resample, "target_res": target_res, "sea_level": sea_level,
               "keep_sea": bool(keep_sea), "geomorphon": gparams,
               "overridden": gparams != mdl.geomorphon, "realism": rmodel,
               "diagnose": bool(diagnose)}
    settings = run_settings(mdl, options)

    if storage.is_url(out):  # an object: one table, no dataset folder of parts
        if shard is not None:
            raise ParameterError(f"{out}: --shard writes a dataset folder of parts on a local "
                                 "or shared filesystem; object-store tables take one task")
        part = out
        try:
            earlier = read_results(out)
        except InputError:  # no table there yet
            earlier = None
    else:
        part = results_part(Path(out), shard)
        earlier = read_results(out) if _exists(Path(out)) else None
    if earlier is not None and not rescore:
        check_settings(earlier, settings, out)
    table = ResultsTable(part, columns())
    done = set() if rescore or earlier is None else _ok_ids(earlier)
    if shard is not None:
        mine = [items[i] for i in shard.select([_size(it.path) for it in items])]
        log.info("shard %s: %d of %d DEMs", shard, len(mine), n)
        items, n = mine, len(mine)
    todo = (it for it in items if it.id not in done)
    skipped = n - sum(1 for it in items if it.id not in done)
    if skipped:
        log.info("%d of %d already scored ok in %s: skipped", skipped, n, out)
    counts = {"ok": 0, "error": 0, "out_of_scale": 0}
    t0 = last = time.perf_counter()
    context = compute_context(cluster) if cluster is not None else contextlib.nullcontext()
    with table, context as client:
        if client is not None:
            rows = _cluster_rows(todo, mdl, options, client)
        else:
            if jobs is None:  # processes pay ~5 s of imports each: only for long catalogs
                jobs = cpu_count() if n - skipped >= PARALLEL_FROM else 1
            rows = _local_rows(todo, mdl, options, jobs)
        for k, row in enumerate(rows, start=skipped + 1):
            row["settings"] = settings
            table.append(row)
            status = row["status"]
            counts[status if status in counts else "error"] += 1
            if status == "ok":
                log.info("%d/%d %s ptrm=%.4f realism=%s", k, n, row["id"], row["ptrm"],
                         f"{row['realism']:.3f}" if "realism" in row else "-")
            else:
                log.warning("%d/%d %s %s: %s", k, n, row["id"], status, row["error"])
            now = time.perf_counter()
            if now - last >= PROGRESS_EVERY_S:
                last = now
                log.info("%d/%d DEMs (%.2f DEMs/s)", k, n, (k - skipped) / (now - t0))
    return CatalogSummary(out=str(out), total=n, skipped=skipped, ok=counts["ok"],
                          failed=counts["error"], out_of_scale=counts["out_of_scale"],
                          seconds=time.perf_counter() - t0)
