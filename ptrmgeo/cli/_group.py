"""A command with sub-commands that prints its help when none is given (study, transfer)."""

from __future__ import annotations

import argparse
from typing import Any


def command_group(subparsers: Any, name: str, *, dest: str, metavar: str,
                  **parser_kw: Any) -> argparse._SubParsersAction:
    """Add the command ``name``; returns its sub-parsers.  Without a sub-command: help, exit 2."""
    p = subparsers.add_parser(name, **parser_kw)
    p.set_defaults(func=lambda _args: (p.print_help(), 2)[1])
    return p.add_subparsers(dest=dest, metavar=metavar)
