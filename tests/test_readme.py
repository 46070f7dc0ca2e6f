"""Every command of the README, run as written on the bundled DEMs (issue 32).

The README's ``bash`` blocks are read here; each command in them must have a check in
``CHECKS`` (a new or edited command without one fails ``test_every_readme_command_has_a
_check``), and each check runs the command in a folder where the README's placeholders
exist: ``catalogs/`` (the repository's), ``DEM.tif`` and ``other.tif`` (bundled DEMs) and
``tiles/`` (a bundled SRTM tile). Commands that need an earlier one's output (a plot of
``forms.tif``) run it first, once per test session.
"""

from __future__ import annotations

import re
import shlex
import shutil
import sys
from collections.abc import Callable
from pathlib import Path

import pandas as pd
import pytest

from ptrmgeo.cli import main

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"


def readme_commands(text: str | None = None) -> list[str]:
    """The commands of the README's bash blocks (after ``pip install ... &&``)."""
    text = README.read_text() if text is None else text
    out = []
    for block in re.findall(r"```bash\n(.*?)```", text, flags=re.S):
        for line in block.splitlines():
            line = line.split("  #")[0].strip()
            if not line:
                continue
            cmd = line.split("&&")[-1].strip()
            out.append(cmd)
    return out


class Readme:
    """A folder holding the README's placeholders; runs its commands there, each once."""

    def __init__(self, root: Path, dems: Path) -> None:
        self.root = root
        (root / "catalogs").symlink_to(REPO / "catalogs", target_is_directory=True)
        shutil.copy(dems / "srtm3_jacksboro_fault_tennessee.tif", root / "DEM.tif")
        shutil.copy(dems / "srtmgl3_boulder_creek_colorado.tif", root / "other.tif")
        (root / "tiles").mkdir()
        shutil.copy(dems / "N42E001.hgt", root / "tiles" / "N42E001.hgt")
        _generated(root)
        self.done: dict[str, tuple[int, str, str]] = {}

    def run(self, cmd: str, capsys: pytest.CaptureFixture, monkeypatch: pytest.MonkeyPatch,
            *extra: str) -> tuple[int, str, str]:
        key = " ".join([cmd, *extra])
        if key in self.done:
            return self.done[key]
        for dep in DEPENDS.get(cmd, ()):
            rc, _, err = self.run(dep, capsys, monkeypatch)
            assert rc == 0, f"{dep} (needed by {cmd}) failed: {err[-2000:]}"
        monkeypatch.chdir(self.root)
        argv = shlex.split(cmd) + list(extra)
        capsys.readouterr()
        if argv[0] == "ptrmgeo":
            rc = main(argv[1:])
        elif argv[:2] == ["python", "examples/simulated_study.py"]:
            sys.path.insert(0, str(REPO / "examples"))
            try:
                import simulated_study
            finally:
                sys.path.pop(0)
            rc = simulated_study.main(argv[2:])
        else:  # pragma: no cover - a new kind of README line: CHECKS must say how
            raise AssertionError(f"cannot run {cmd!r}")
        out, err = capsys.readouterr()
        self.done[key] = (rc, out, err)
        return self.done[key]


def _generated(root: Path) -> None:
    """A generator's outputs as its author holds them: two versions of .npy height maps in
    decimetres on 30 m cells (``out/v1``, ``out/v2``) and GeoTIFFs (``generated/``)."""
    import numpy as np

    from ptrmgeo.synth.api import synth

    for version, kind in (("v1", "SP"), ("v2", "SF")):
        folder = root / "out" / version
        folder.mkdir(parents=True)
        for seed in (1, 2):
            z = synth(kind, size=448, cell=30.0, seed=seed, relief="hills").values
            np.save(folder / f"{kind}{seed}.npy", np.round(z * 10.0).astype(np.uint16))
    (root / "generated").mkdir()
    for seed in (1, 2):
        synth("SR", size=128, cell=200.0, seed=seed).rio.to_raster(
            root / "generated" / f"SR{seed}.tif")


@pytest.fixture(scope="session")
def readme_dir(tmp_path_factory: pytest.TempPathFactory, dems: Path) -> Readme:
    return Readme(tmp_path_factory.mktemp("readme"), dems)


# --------------------------------------------------------------------------- checks
# each: (result of the run, the folder) -> assertions. Keys are the README's lines.

def _ok(res: tuple[int, str, str]) -> None:
    rc, out, err = res
    assert rc == 0, f"exit {rc}\n{out[-2000:]}\n{err[-2000:]}"


def _quick_start(res, root: Path) -> None:
    _ok(res)
    table = pd.read_csv(root / "scores.csv")
    assert len(table) == 11
    assert (table["status"] == "ok").sum() == 8 and (table["status"] == "out_of_scale").sum() == 3
    assert table.loc[table["status"] == "ok", "ptrm"].between(0, 1).all()


def _forms_tif(res, root: Path) -> None:
    _ok(res)
    import rasterio

    with rasterio.open(root / "forms.tif") as f:
        assert f.dtypes[0] == "uint8" and f.crs.to_epsg() == 32611


def _mosaic(res, root: Path) -> None:
    _ok(res)
    from ptrmgeo.io.zarr_store import open_result

    ds = open_result(root / "mosaic.zarr")
    assert set(ds.data_vars) >= {"forms", "ternary", "intensity"}
    assert ds["forms"].shape == (1201, 1201)


def _explain(res, root: Path) -> None:
    _ok(res)
    assert "cell row 300, col 500" in res[1] and "form " in res[1]


def _score_two(res, root: Path) -> None:
    _ok(res)
    table = pd.read_parquet(root / "scores.parquet")
    assert len(table) == 2 and set(table["model"]) == {"paper-eq1"}


def _map(res, root: Path) -> None:
    _ok(res)
    assert "rows x cols" in res[1]
    from ptrmgeo.io.zarr_store import open_result

    assert open_result(root / "ptrm.zarr")["ptrm"].attrs["model"] == "realism-v2"


def _diagnose(res, root: Path) -> None:
    _ok(res)
    assert (root / "why.png").stat().st_size > 10_000


def _study(res, root: Path) -> None:
    _ok(res)
    table = pd.read_csv(root / "study" / "fit_table.csv")
    assert table["score"].notna().sum() >= 12


def _fit(res, root: Path) -> None:
    _ok(res)
    assert (root / "model.json").is_file() and (root / "report.md").is_file()
    assert "R2=" in res[1]


def _evaluate(sets: int, compared: bool) -> Callable[..., None]:
    def check(res, root: Path) -> None:
        _ok(res)
        report = root / "report"
        assert (report / "index.html").stat().st_size > 1000
        assert len(pd.read_parquet(report / "sets.parquet")) == sets
        dems = pd.read_parquet(report / "dems.parquet")
        assert len(dems) == 2 * sets and dems["realism"].between(0, 1).all()
        if compared:  # v2 against v1, with the verdict
            comp = pd.read_parquet(report / "comparisons.parquet")
            assert len(comp) == 1 and comp["verdict"].str.len().gt(10).all()

    return check


def _plot_png(name: str) -> Callable[..., None]:
    def check(res, root: Path) -> None:
        _ok(res)
        assert (root / name).stat().st_size > 10_000

    return check


CMD_SCORE = "ptrmgeo score catalogs/sample.csv --out scores.csv"
CMD_FORMS = ("ptrmgeo geomorphons catalogs/dems/srtm30m_bigtujunga_utm11.tif forms.tif "
             "--search 10")
CMD_MOSAIC = ("ptrmgeo geomorphons 'tiles/*.hgt' mosaic.zarr --search 10 --outputs "
              "forms,ternary,intensity")
CMD_MAP = "ptrmgeo map 'tiles/*.hgt' ptrm.zarr --window 100km --step 10km"
CMD_CLUSTER = (CMD_MAP + " --cluster slurm --workers 8 --threads-per-worker 16 "
               "--memory-limit 64GB")
CMD_STUDY = "python examples/simulated_study.py --out study --per-category 4 --no-render"
CMD_FIT = "ptrmgeo fit study/fit_table.csv --target score --out model.json --report report.md"
CMD_TRAIN = "ptrmgeo realism train --data ../shared/data --out model.json --report report.md"

CHECKS: dict[str, Callable[..., None]] = {
    CMD_SCORE: _quick_start,
    CMD_FORMS: _forms_tif,
    CMD_MOSAIC: _mosaic,
    "ptrmgeo explain catalogs/dems/srtm30m_bigtujunga_utm11.tif 300 500 --search 10": _explain,
    "ptrmgeo score DEM.tif other.tif --out scores.parquet --model paper-eq1": _score_two,
    CMD_MAP: _map,
    "ptrmgeo diagnose DEM.tif --out why.png": _diagnose,
    CMD_STUDY: _study,
    CMD_FIT: _fit,
    "ptrmgeo plot forms forms.tif forms.png": _plot_png("forms.png"),
    "ptrmgeo plot forms mosaic.zarr mosaic.png": _plot_png("mosaic.png"),
    "ptrmgeo plot histogram DEM.tif histogram.png --search 10": _plot_png("histogram.png"),
    "ptrmgeo plot ptrm-map ptrm.zarr ptrm.png": _plot_png("ptrm.png"),
    "ptrmgeo evaluate out/v1 out/v2 --out report/ --cell-size 30m --z-scale 0.1":
        _evaluate(2, True),
    "ptrmgeo evaluate generated/*.tif --out report/ --type fluvial": _evaluate(1, False),
}
#: commands checked by their own test below (they need what a test machine lacks)
SPECIAL = {CMD_CLUSTER, CMD_TRAIN, "python -m pytest -q"}
NOT_YET: set[str] = set()
DEPENDS = {
    "ptrmgeo plot forms forms.tif forms.png": (CMD_FORMS,),
    "ptrmgeo plot forms mosaic.zarr mosaic.png": (CMD_MOSAIC,),
    "ptrmgeo plot ptrm-map ptrm.zarr ptrm.png": (CMD_MAP,),
    CMD_FIT: (CMD_STUDY,),
}


def test_every_readme_command_has_a_check():
    commands = readme_commands()
    assert len(commands) == len(set(commands)), "a README command appears twice"
    assert set(commands) == set(CHECKS) | SPECIAL | NOT_YET


def test_readme_parser_takes_the_command_after_pip_install():
    text = "```bash\npip install -e . && ptrmgeo score a.csv --out s.csv\n" \
           "ptrmgeo map a b  # comment\n```\n"
    assert readme_commands(text) == ["ptrmgeo score a.csv --out s.csv", "ptrmgeo map a b"]


@pytest.mark.parametrize("cmd", list(CHECKS), ids=lambda c: c.split(" ")[1] + ":" +
                         "_".join(c.split(" ")[2:4]))
def test_readme_command_runs_as_written(cmd, readme_dir, capsys, monkeypatch):
    CHECKS[cmd](readme_dir.run(cmd, capsys, monkeypatch), readme_dir.root)


def test_readme_cluster_command_builds_its_jobs(readme_dir, capsys, monkeypatch):
    """As written (its options give each job's cores and memory, so no jobqueue config is
    needed); --dry-run builds the jobs without a Slurm (a real one: tests/test_slurm.py)."""
    rc, out, err = readme_dir.run(CMD_CLUSTER, capsys, monkeypatch, "--dry-run")
    assert rc == 0, err
    assert "would submit 8 job(s)" in out and "--cpus-per-task=16" in out


def test_readme_realism_train_says_what_it_needs(readme_dir, capsys, monkeypatch):
    """The corpus is not bundled: without it the command stops at once, naming it."""
    monkeypatch.delenv("PTRMGEO_REAL_DATA", raising=False)
    rc, _, err = readme_dir.run(CMD_TRAIN, capsys, monkeypatch)
    assert rc == 2
    assert "40 of them are not under" in err and "real/N42E001.hgt" in err
    assert "--data DIR" in err and "Traceback" not in err
