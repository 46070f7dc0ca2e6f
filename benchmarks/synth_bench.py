"""Time each synthetic-terrain generator, beside the previous generators; write JSON + Markdown.

    python benchmarks/synth_bench.py [--size 512] [--large 2048] [--repeat 3]
                                     [--baseline 86d77e6] [--out benchmarks/results]

Each kind is run once small to compile (numba caches to disk), then ``--repeat`` times with
different seeds at ``--size``, and once at ``--large`` for the landscape-evolution kinds
(SF, the speed target of issue 13).  Both wall-clock and CPU seconds (``process_time`` of
this process: the generators are serial, so on a machine shared with other jobs CPU time
is the fair number and wall time the one a user waits) are recorded.  With ``--baseline
REV`` the same measurement runs first on the package as it was at git revision REV
(extracted with ``git archive`` into a temporary folder and imported from there in a
subprocess), so old and new are timed under the same load.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _time(fn) -> tuple[float, float]:
    w, c = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - w, time.process_time() - c


def measure(size: int, repeat: int, large: int, large_kinds: list[str]) -> list[dict]:
    """Best/median wall and CPU seconds per DEM for every kind of the importable package."""
    import numpy as np

    from ptrmgeo.synth.api import KINDS, synth

    rows = []
    for kind in KINDS:
        synth(kind, size=32, seed=0)  # compile / load the numba cache
        walls, cpus = [], []
        for r in range(repeat):
            w, c = _time(lambda r=r, k=kind: np.asarray(synth(k, size=size, seed=100 + r).values))
            walls.append(w)
            cpus.append(c)
        rows.append({"kind": kind, "title": KINDS[kind].title, "size": size,
                     "best_wall_s": round(min(walls), 3),
                     "median_wall_s": round(statistics.median(walls), 3),
                     "best_cpu_s": round(min(cpus), 3), "runs": repeat})
        print(f"{kind} {size}²: wall best {min(walls):.3f} s, cpu best {min(cpus):.3f} s",
              flush=True)
        if large and kind in large_kinds:
            w, c = _time(lambda k=kind: synth(k, size=large, seed=100))
            rows.append({"kind": kind, "title": KINDS[kind].title, "size": large,
                         "best_wall_s": round(w, 3), "median_wall_s": round(w, 3),
                         "best_cpu_s": round(c, 3), "runs": 1})
            print(f"{kind} {large}²: wall {w:.1f} s, cpu {c:.1f} s", flush=True)
    return rows


def baseline(rev: str, args: argparse.Namespace) -> list[dict]:
    """:func:`measure` run on the package at git revision ``rev`` (in a subprocess)."""
    with tempfile.TemporaryDirectory() as tmp:
        archive = subprocess.run(["git", "-C", str(REPO), "archive", rev, "ptrmgeo"],
                                 check=True, capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", tmp], input=archive, check=True)
        out = Path(tmp) / "rows.json"
        env = {**os.environ, "PYTHONPATH": tmp}
        subprocess.run([sys.executable, __file__, "--measure-only", str(out),
                        "--size", str(args.size), "--repeat", str(args.repeat),
                        "--large", str(args.large)], check=True, env=env, cwd=tmp)
        return json.loads(out.read_text())


def _table(rows: list[dict], old: dict[tuple[str, int], dict]) -> list[str]:
    lines = ["| kind | generator | cells | best CPU s | best wall s | median wall s | "
             "previous best CPU s | previous best wall s |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        o = old.get((r["kind"], r["size"]), {})
        lines.append(f"| {r['kind']} | {r['title']} | {r['size']}² | {r['best_cpu_s']:.3f} | "
                     f"{r['best_wall_s']:.3f} | {r['median_wall_s']:.3f} | "
                     f"{o.get('best_cpu_s', float('nan')):.3f} | "
                     f"{o.get('best_wall_s', float('nan')):.3f} |")
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--large", type=int, default=2048, help="0 = skip the large run")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--baseline", default=None, metavar="REV",
                    help="also time the generators of this git revision")
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results")
    ap.add_argument("--measure-only", type=Path, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.measure_only is not None:
        rows = measure(args.size, args.repeat, args.large, ["SF"])
        args.measure_only.write_text(json.dumps(rows))
        return
    old_rows = baseline(args.baseline, args) if args.baseline else []
    rows = measure(args.size, args.repeat, args.large, ["SF"])
    import numba
    import numpy as np

    load = os.getloadavg()
    env = {
        "python": platform.python_version(), "numpy": np.__version__, "numba": numba.__version__,
        "machine": platform.machine(), "cpu_count": os.cpu_count(),
        "numba_threads": numba.get_num_threads(), "load_average": [round(v, 2) for v in load],
        "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "baseline": args.baseline,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "synth.json").write_text(json.dumps(
        {"env": env, "results": rows, "baseline_results": old_rows}, indent=1))
    old = {(r["kind"], r["size"]): r for r in old_rows}
    lines = [
        "# Synthetic terrain generators: seconds per DEM at 200 m",
        "",
        f"{env['date_utc']}, Python {env['python']}, numpy {env['numpy']}, numba "
        f"{env['numba']}, {env['cpu_count']} CPUs shared with other jobs (load average "
        f"{load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f} at the end): wall times are inflated "
        "by the load; CPU time (`process_time`, the generators are serial) is the fair "
        "number.  'previous' = the generators at "
        f"{args.baseline or '(none)'}, timed in the same run.",
        "",
        *_table(rows, old),
    ]
    (args.out / "synth.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out / 'synth.json'} and {args.out / 'synth.md'}")


if __name__ == "__main__":
    main()
