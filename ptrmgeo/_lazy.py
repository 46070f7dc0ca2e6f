"""Public names of a package loaded from their modules on first use (PEP 562), so that
importing the package (and the CLI's ``--help``) pays for nothing it does not use."""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterable, Mapping
from typing import Any


def lazy_attributes(owner: str, public: Mapping[str, str], names: Iterable[str], *,
                    packages: Iterable[str] = ()) -> tuple[Callable[[str], Any],
                                                          Callable[[], list[str]]]:
    """``(__getattr__, __dir__)`` for package ``owner``: ``public`` maps a name to the
    module that defines it, ``packages`` are subpackages returned themselves, ``names``
    is what ``dir()`` lists.

    Examples
    --------
    >>> getattr_, dir_ = lazy_attributes("pkg", {"sqrt": "math"}, ["sqrt"])
    >>> getattr_("sqrt")(4.0), dir_()
    (2.0, ['sqrt'])
    """
    packages = tuple(packages)
    listed = sorted(names)

    def __getattr__(name: str) -> Any:
        if name in packages:
            return importlib.import_module(f"{owner}.{name}")
        module = public.get(name)
        if module is None:
            raise AttributeError(f"module {owner!r} has no attribute {name!r}")
        return getattr(importlib.import_module(module), name)

    def __dir__() -> list[str]:
        return list(listed)

    return __getattr__, __dir__
