"""pytest set-up shared by tests/ and the doctests of ptrmgeo (``--doctest-modules``).

Docstring examples open the bundled DEMs by repository-relative paths
(``catalogs/dems/...``), as the README does, so every doctest runs in the repository
root.  Modules that need the optional PyTorch are not collected for doctests where it is
not installed (their tests skip themselves with the install hint).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent

collect_ignore: list[str] = []
if importlib.util.find_spec("torch") is None:
    collect_ignore += [f"ptrmgeo/transfer/{m}.py" for m in ("apply", "model", "train")]


@pytest.fixture(autouse=True)
def _doctests_run_in_the_repository_root(request: pytest.FixtureRequest,
                                         monkeypatch: pytest.MonkeyPatch) -> None:
    from _pytest.doctest import DoctestItem

    if isinstance(request.node, DoctestItem):
        monkeypatch.chdir(ROOT)
