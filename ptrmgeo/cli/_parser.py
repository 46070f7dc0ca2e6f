"""The argument parser of every command: a mistyped option names the closest real ones.

argparse leaves options it does not know to the top-level parser, which prints its own
usage (``ptrmgeo [-h] ... COMMAND``) and no hint.  :class:`Parser` instead reports them
with the usage of the sub-command that was given and, for each, the closest option names
of that sub-command (``--modle`` -> ``--model``).  Sub-parsers inherit the class, so the
same holds for errors a sub-command raises itself (a required ``--out`` missing because
it was typed ``--otu``).
"""

from __future__ import annotations

import argparse
import difflib
from collections.abc import Sequence
from typing import Any, NoReturn


def _option_name(token: str) -> str | None:
    """``--modle=x`` -> ``--modle``; ``-o`` -> ``-o``; values and negative numbers: None."""
    if not token.startswith("-") or token in ("-", "--"):
        return None
    name = token.split("=", 1)[0]
    if name.startswith("--"):
        return name
    return name if len(name) == 2 and name[1].isalpha() else None


class Parser(argparse.ArgumentParser):
    """``ArgumentParser`` whose errors suggest the closest options of the sub-command."""

    _seen: list[str]

    def parse_known_args(self, args: Sequence[str] | None = None,
                         namespace: argparse.Namespace | None = None) -> Any:
        import sys

        self._seen = list(sys.argv[1:] if args is None else args)
        return super().parse_known_args(args, namespace)

    def parse_args(self, args: Sequence[str] | None = None,  # type: ignore[override]
                   namespace: argparse.Namespace | None = None) -> argparse.Namespace:
        ns, extras = self.parse_known_args(args, namespace)
        if extras:
            _chosen(self, ns).error(f"unrecognized arguments: {' '.join(extras)}")
        return ns

    def unknown_options(self) -> list[str]:
        """Options among the arguments this parser saw that it does not define."""
        known = self._option_string_actions
        out: list[str] = []
        for token in getattr(self, "_seen", []):
            name = _option_name(token)
            if name is not None and name not in known and name not in out:
                out.append(name)
        return out

    def suggestions(self) -> list[str]:
        """One line per unknown option: the closest option names of this parser."""
        options = sorted({s for s in self._option_string_actions
                          if s.startswith("--") and s not in ("--help", "--version")})
        lines = []
        for name in self.unknown_options():
            close = difflib.get_close_matches(name, options, n=3, cutoff=0.6)
            if close:
                lines.append(f"{name}: did you mean {' or '.join(close)}?")
            else:
                lines.append(f"{name}: not an option of '{self.prog}' (see {self.prog} -h)")
        return lines

    def error(self, message: str) -> NoReturn:
        hints = self.suggestions()
        if hints:
            message = message + "\n" + "\n".join(hints)
        super().error(message)


def _chosen(parser: argparse.ArgumentParser, ns: argparse.Namespace) -> Any:
    """The deepest sub-parser that ``ns`` went through (``plot`` -> ``plot forms``)."""
    while True:
        sub = next((a for a in parser._actions if isinstance(a, argparse._SubParsersAction)),
                   None)
        name = getattr(ns, sub.dest, None) if sub is not None and sub.dest else None
        if sub is None or name is None or name not in sub.choices:
            return parser
        parser = sub.choices[name]
