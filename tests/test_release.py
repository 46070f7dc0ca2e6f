"""An installed release: a real non-editable ``pip install`` into a fresh virtual
environment, run from outside the clone (issue 29, item 5).

The venv sees this machine's packages (``--system-site-packages``), so only ptrmgeo itself
is built and installed (~20-30 s, most of it pip's isolated build of the wheel).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
REAL = 8  #: real members of the packaged reference


@pytest.fixture(scope="module")
def release(tmp_path_factory):
    """(venv python, venv ptrmgeo script, a folder outside the clone)."""
    base = tmp_path_factory.mktemp("release")
    source = base / "source"  # the package's files only, so the build leaves the clone be
    source.mkdir()
    shutil.copytree(REPO / "ptrmgeo", source / "ptrmgeo",
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(REPO / name, source / name)
    venv = base / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", str(venv)],
                   check=True, capture_output=True)
    py = venv / "bin" / "python"
    done = subprocess.run([str(py), "-m", "pip", "install", "--no-deps", "-q", str(source)],
                          capture_output=True, text=True, cwd=base)
    if done.returncode != 0:
        text = done.stdout + done.stderr
        if "No matching distribution" in text or "Could not find a version" in text:
            pytest.skip(f"pip cannot fetch the build requirements here: {text[-300:]}")
        raise AssertionError(text[-3000:])
    outside = base / "elsewhere"
    outside.mkdir()
    return py, venv / "bin" / "ptrmgeo", outside


def _run(cmd, cwd):
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    return subprocess.run([str(c) for c in cmd], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=600)


@pytest.mark.slow
def test_installed_release_reference_check_outside_a_clone(release):
    py, script, outside = release
    where = _run([py, "-c", "import ptrmgeo; print(ptrmgeo.__file__)"], outside)
    assert "site-packages" in where.stdout and str(REPO) not in where.stdout, where.stdout
    # outside a clone: the real members cannot be checked, and it says so (not "stale")
    done = _run([script, "reference", "--check", "--no-synthetic"], outside)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "stale" not in done.stdout
    assert f"{REAL} real member(s) not checked" in done.stdout
    assert "ship with the repository (catalogs/dems/)" in done.stdout
    assert "--root CLONE" in done.stdout
    # pointed at a clone, the installed release checks them
    done = _run([script, "reference", "--check", "--no-synthetic", "--root", REPO], outside)
    assert done.returncode == 0, done.stdout + done.stderr
    assert f"{REAL} of 26 members checked: all hash as recorded" in done.stdout
    # the same from the clone's root, without --root
    done = _run([script, "reference", "--check", "--no-synthetic"], REPO)
    assert done.returncode == 0 and f"{REAL} of 26 members checked" in done.stdout
