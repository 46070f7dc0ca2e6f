"""Rebuild ``realism_windows_small.csv.gz``: windows of 12 corpus DEMs and of every fake.

Run from the repository root with the shared corpus beside it (``../shared/data``)::

    PYTHONPATH=. python tests/data/make_realism_fixture.py [--cache DIR]

The corpus is built exactly as ``ptrmgeo realism train`` builds it (class counts and
same-class pair counts at search 3, 10 and 20); kept: two real DEMs per terrain type,
every other window of each (at most 12), and every other window of every fake kind and
seed (at most 8).
"""

from __future__ import annotations

import argparse
from pathlib import Path

REAL = ("canberra", "carson_sink", "gabon", "monterey_big_sur", "napa_sonoma",
        "pyrenees_andorra", "sacramento_delta", "salinas_valley", "san_joaquin_valley",
        "sequoia_kings_whitney", "strait_of_georgia", "toiyabe_range")


def main() -> None:
    from ptrmgeo.realism.corpus import CorpusSpec, build_corpus

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache", default=None, help="forms cache (never changes the result)")
    args = ap.parse_args()
    corpus = build_corpus(CorpusSpec(cache_dir=args.cache))
    win = corpus[corpus["scope"] == "window"]
    keep = []
    for dem, rows in win.groupby("dem", sort=True):
        if rows["real"].iloc[0] == 1 and dem not in REAL:
            continue
        most = 12 if rows["real"].iloc[0] == 1 else 8
        keep.append(rows.sort_values(["row0", "col0"]).iloc[::2].head(most))
    out = __import__("pandas").concat(keep)
    cols = ["dem", "group", "terrain", "category", "real"] + [
        c for c in out.columns if c.startswith(("n_", "pair_", "pairs@"))]
    path = Path(__file__).with_name("realism_windows_small.csv.gz")
    out[cols].to_csv(path, index=False)
    print(f"{len(out)} windows -> {path}")


if __name__ == "__main__":
    main()
