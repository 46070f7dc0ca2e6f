"""Shared fixtures: bundled DEMs and the GRASS oracle."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings

# CI runs a fixed set of hypothesis examples (derandomized), so a submission's result does
# not depend on the draw; local runs keep exploring new examples.
settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")

REPO = Path(__file__).resolve().parents[1]
DEMS = REPO / "catalogs" / "dems"


def _find_oracle() -> tuple[Path | None, str]:
    env = os.environ.get("PTRMGEO_GRASS_ORACLE")
    candidates = [Path(env)] if env else []
    candidates.append(REPO.parent / "shared" / "tools" / "grass_geomorphon")
    for c in candidates:
        if c.is_file():
            if shutil.which("grass") is None:
                return None, "GRASS GIS ('grass' on PATH, Debian grass-core) is not installed"
            return c, ""
    return None, ("GRASS oracle ../shared/tools/grass_geomorphon not found "
                  "(set PTRMGEO_GRASS_ORACLE)")


ORACLE, ORACLE_MISSING = _find_oracle()


@pytest.fixture(scope="session")
def dems() -> Path:
    """Folder of the real DEMs bundled in the repository."""
    return DEMS


@pytest.fixture(scope="session")
def grass_oracle():
    """Callable ``run(in_tif, out_dir, *options, outputs=("forms",)) -> {name: array}``.

    Runs real GRASS r.geomorphon; skips the test where GRASS or the oracle is absent.
    Arrays come back as read from the oracle's GeoTIFFs (forms uint8 with 0 = NULL,
    ternary/positive/negative uint16 with 65535 = NULL, floats with NaN).
    """
    if ORACLE is None:
        pytest.skip(ORACLE_MISSING)
    import rasterio

    def run(in_tif, out_dir, *options, outputs=("forms",)):
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        cmd = [str(ORACLE), str(in_tif)]
        forms_path = out_dir / "forms.tif"
        cmd.append(str(forms_path) if "forms" in outputs else "-")
        for name in outputs:
            if name != "forms":
                cmd += ["--out", f"{name}={out_dir / (name + '.tif')}"]
        cmd += [str(o) for o in options]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"oracle failed: {' '.join(cmd)}\n{proc.stderr}")
        result = {}
        for name in outputs:
            with rasterio.open(out_dir / (name + ".tif")) as src:
                result[name] = src.read(1)
        return result

    return run


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)
