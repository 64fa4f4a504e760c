"""X11 displays for the real-window tests, the viewer bench and the screenshot script.

Xvfb gives a virtual screen; these find a display number nobody uses, start
the server there and wait until it is up.
"""
from __future__ import annotations

import contextlib
import subprocess
import time
from pathlib import Path
from typing import Iterator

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


@contextlib.contextmanager
def virtual_display(first: int = 150, screen: str = "1280x800x24") -> Iterator[str]:
    """``":n"`` of an Xvfb of its own (``screen``: WIDTHxHEIGHTxDEPTH), stopped after the block.

    The display number is the first free one from ``first``; the server is up
    (its socket made) when the block starts.
    """
    n = free_display(first)
    xvfb = subprocess.Popen(["Xvfb", f":{n}", "-screen", "0", screen, "-nolisten", "tcp"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        wait_for_display(n)
        yield f":{n}"
    finally:
        xvfb.terminate()
        xvfb.wait(timeout=10)
