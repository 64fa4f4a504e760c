"""X11 displays for the real-window tests, the viewer bench and the screenshot script.

Xvfb gives a virtual screen; these find a display number nobody uses and wait
until its server is up.
"""
from __future__ import annotations

import time
from pathlib import Path

# X servers put their sockets and lock files here (fixed by X11, not configurable)
X11_SOCKETS = Path("/tmp") / ".X11-unix"
X11_LOCKS = Path("/tmp")


def free_display(first: int = 150) -> int:
    """A display number no X server uses (no socket, no lock file)."""
    for n in range(first, first + 100):
        if not (X11_SOCKETS / f"X{n}").exists() and not (X11_LOCKS / f".X{n}-lock").exists():
            return n
    raise RuntimeError("no free X display number")


def wait_for_display(n: int, timeout: float = 5.0) -> None:
    """Until the X server of display ``n`` has made its socket."""
    end = time.time() + timeout
    while not (X11_SOCKETS / f"X{n}").exists() and time.time() < end:
        time.sleep(0.05)
