"""The public names of ``import ptrmgeo`` keep meaning one object, whatever was imported."""

from __future__ import annotations

import subprocess
import sys


def test_callable_packages_stay_callable():
    code = (
        "import ptrmgeo, warnings\n"
        "warnings.simplefilter('ignore')\n"
        "dem = ptrmgeo.synth('SM', size=64, seed=1)\n"
        "import ptrmgeo.synth.api, ptrmgeo.ptrm.api, ptrmgeo.ptrm.model\n"
        "a = ptrmgeo.ptrm(dem).score\n"
        "b = ptrmgeo.ptrm(dem).score\n"
        "assert a == b\n"
        "assert ptrmgeo.synth('SM', size=64, seed=1).equals(dem)\n"
        "f = ptrmgeo.geomorphons(dem, search=3)\n"
        "assert f.dtype == 'uint8' and f.shape == (64, 64)\n"
        "print('ok')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"


def test_help_is_light():
    """``ptrmgeo --help`` must not import numba, dask or xarray."""
    code = ("import sys; from ptrmgeo.cli import build_parser; build_parser(); "
            "print(','.join(m for m in ('numba', 'dask', 'xarray', 'pandas') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == ""
