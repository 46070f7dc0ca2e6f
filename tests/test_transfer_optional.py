"""The transfer extra stays optional: no torch in the core, a clear message without it."""

from __future__ import annotations

import subprocess
import sys

import pytest

from ptrmgeo.cli import main


def test_core_and_cli_parser_do_not_import_torch():
    code = (
        "import sys, ptrmgeo, ptrmgeo.cli, ptrmgeo.transfer\n"
        "ptrmgeo.cli.build_parser()\n"
        "assert 'torch' not in sys.modules, 'torch imported'\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


@pytest.mark.parametrize("action", [
    ["train", "real.csv", "synth.csv", "--out", "ckpt"],
    ["apply", "ckpt", "dem.tif", "out.tif", "--direction", "s2r"],
])
def test_without_torch_the_cli_says_how_to_install_it(monkeypatch, capsys, action):
    monkeypatch.setitem(sys.modules, "torch", None)  # makes `import torch` fail
    assert main(["transfer", *action]) == 2
    err = capsys.readouterr().err
    assert "needs PyTorch" in err and "pip install 'ptrmgeo[transfer]'" in err
    assert "Traceback" not in err


def test_transfer_without_action_prints_help(capsys):
    assert main(["transfer"]) == 2
    assert "train" in capsys.readouterr().out
