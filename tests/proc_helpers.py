"""Helpers for the tests that kill a running ``ptrmgeo`` process midway."""

from __future__ import annotations

import signal
import subprocess
import time
from collections.abc import Callable

__all__ = ["kill_when"]


def kill_when(proc: subprocess.Popen, ready: Callable[[], bool], *, timeout: float,
              poll: float = 0.05, what: str = "the process") -> None:
    """SIGKILL ``proc`` as soon as ``ready()`` is true (or after ``timeout`` s), asserting
    that it was still running then; it is killed and reaped whatever happens."""
    deadline = time.monotonic() + timeout
    try:
        while time.monotonic() < deadline and proc.poll() is None and not ready():
            time.sleep(poll)
        assert proc.poll() is None, f"{what} finished before it could be killed"
        proc.send_signal(signal.SIGKILL)
        proc.wait(30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(30)
