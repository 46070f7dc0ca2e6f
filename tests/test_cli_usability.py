"""The command line's own help to a newcomer: mistyped options, the first-run compile notice."""

from __future__ import annotations

import logging

import pytest

from ptrmgeo.cli import main


def _error(argv, capsys) -> str:
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    return capsys.readouterr().err


def test_mistyped_option_names_the_subcommand_and_the_closest_options(capsys):
    err = _error(["score", "a.csv", "--out", "s.csv", "--modle", "paper-eq1"], capsys)
    assert "usage: ptrmgeo score" in err and "usage: ptrmgeo [-h]" not in err
    assert "ptrmgeo score: error: unrecognized arguments: --modle paper-eq1" in err
    assert "--modle: did you mean --model?" in err
    # a required option typed wrong: the missing one is named, and what was meant
    err = _error(["fit", "scores.csv", "--target", "score", "--otu", "m.json"], capsys)
    assert "ptrmgeo fit: error: the following arguments are required: --out" in err
    assert "--otu: did you mean --out" in err
    # nested sub-commands: their own usage; --help is never the suggestion
    err = _error(["plot", "forms", "a.tif", "b.png", "--titel", "x"], capsys)
    assert "usage: ptrmgeo plot forms" in err and "--titel: did you mean --title?" in err
    assert "--help" not in err.split("did you mean")[1]
    err = _error(["study", "design", "cat.csv", "--out", "p.csv", "--veiwers", "3"], capsys)
    assert "--veiwers: did you mean --viewers?" in err
    # nothing close: says so; negative numbers are values, not options
    err = _error(["score", "a.csv", "--out", "s.csv", "--sea-level", "-5", "--zzz"], capsys)
    assert "--zzz: not an option of 'ptrmgeo score'" in err and "-5" not in err


def test_first_run_says_once_that_the_kernels_compile(monkeypatch, caplog, dems, tmp_path):
    from ptrmgeo.geomorphon import firstrun

    assert firstrun.kernels_cached() in (True, False)
    monkeypatch.setattr(firstrun, "kernels_cached", lambda: False)  # as in a fresh install
    monkeypatch.setattr(firstrun, "_announced", False)
    caplog.set_level(logging.INFO)
    dem = str(dems / "srtm30m_bigtujunga_utm11.tif")
    assert main(["geomorphons", dem, str(tmp_path / "a.tif")]) == 0
    assert main(["geomorphons", dem, str(tmp_path / "b.tif")]) == 0
    notices = [r for r in caplog.records if "compiling the geomorphon kernels" in r.message]
    assert len(notices) == 1 and "first run only" in notices[0].message
    assert "minutes" in notices[0].message
    # said before the work starts: before the first record of the run's progress
    first = caplog.records.index(notices[0])
    assert not any("cells in" in r.getMessage() for r in caplog.records[:first])
    # a warm cache: nothing said
    monkeypatch.setattr(firstrun, "kernels_cached", lambda: True)
    monkeypatch.setattr(firstrun, "_announced", False)
    assert firstrun.announce_compile() is False


def test_map_logs_name_sizes_rows_by_cols(dems, tmp_path, caplog, capsys):
    """One naming of a map's size in every log line and the summary (issue 32: "9x12" and
    "12 x 9 cells" for the same map)."""
    import re

    from ptrmgeo.io.zarr_store import open_result

    caplog.set_level(logging.INFO)
    store = tmp_path / "m.zarr"
    dem = dems / "srtm3_jacksboro_fault_tennessee.tif"  # not square once at 200 m
    assert main(["map", str(dem), str(store), "--window", "64", "--step", "8"]) == 0
    rows, cols = open_result(store)["ptrm"].shape
    assert rows != cols
    text = caplog.text + capsys.readouterr().out
    assert f"PTRM map {rows} x {cols} cells (rows x cols" in text
    assert f"{rows} x {cols} cells" in caplog.text  # the store's own log line
    assert f"{cols} x {rows}" not in text and f"{cols}x{rows}" not in text
    grid = re.search(r"(\d+) x (\d+) cells \(rows x cols\) of 200 m", caplog.text)
    assert grid is not None
    # the grid tiles into the map: ceil(rows / step) x ceil(cols / step)
    assert (-(-int(grid[1]) // 8), -(-int(grid[2]) // 8)) == (rows, cols)
