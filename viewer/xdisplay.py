"""X11 displays: whether one answers (the viewer), and virtual ones for the tests and bench.

Xvfb gives a virtual screen; these find a display number nobody uses, start
the server there and wait until it is up.
"""
from __future__ import annotations

import contextlib
import re
import socket
import subprocess
import time
from pathlib import Path
from typing import Iterator

# X servers put their sockets and lock files here (fixed by X11, not configurable)
X11_SOCKETS = Path("/tmp") / ".X11-unix"
X11_LOCKS = Path("/tmp")


def display_socket(n: int) -> Path:
    """The socket file of local display ``:n``."""
    return X11_SOCKETS / f"X{n}"


def free_display(first: int = 150) -> int:
    """A display number no X server uses (no socket, no lock file)."""
    for n in range(first, first + 100):
        if not display_socket(n).exists() and not (X11_LOCKS / f".X{n}-lock").exists():
            return n
    raise RuntimeError("no free X display number")


def lock_owner(n: int) -> int | None:
    """The process id in display ``n``'s lock file (its server), or None."""
    try:
        return int((X11_LOCKS / f".X{n}-lock").read_text().strip())
    except (OSError, ValueError):
        return None


def wait_for_display(n: int, timeout: float = 30.0, server: subprocess.Popen | None = None) -> bool:
    """Until display ``n`` accepts connections (or ``server`` has exited); whether it does.

    The bound is generous: a first Xvfb on a loaded machine can take seconds to
    make its socket, and a display handed out before that fails the client.
    """
    end = time.time() + timeout
    while time.time() < end:
        if display_answers(f":{n}"):
            return True
        if server is not None and server.poll() is not None:
            return False
        time.sleep(0.05)
    return False


def display_answers(display: str) -> bool:
    """Whether a local X display (``:N`` or ``unix:N``) accepts a connection; a remote
    display (``host:N``) is not probed and counts as answering."""
    m = re.fullmatch(r"(?:unix)?:(\d+)(?:\.\d+)?", display)
    if not m:
        return True
    path = str(display_socket(int(m.group(1))))
    for address in (path, "\0" + path):   # the socket file, then Linux's abstract name
        with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
            s.settimeout(2.0)
            try:
                s.connect(address)
                return True
            except OSError:
                continue
    return False


@contextlib.contextmanager
def virtual_display(first: int = 150, screen: str = "1280x800x24") -> Iterator[str]:
    """``":n"`` of an Xvfb of its own (``screen``: WIDTHxHEIGHTxDEPTH), stopped after the block.

    The display number is the first free one from ``first``; the server is up
    (its socket made) when the block starts. Another process starting a server
    on the same number at the same moment makes ours exit ("server already
    active"): the next free number is tried, so the block never runs on a
    server that someone else will stop.
    """
    xvfb, n = None, first
    for _ in range(10):
        n = free_display(n)
        xvfb = subprocess.Popen(["Xvfb", f":{n}", "-screen", "0", screen, "-nolisten", "tcp"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        up = wait_for_display(n, server=xvfb)
        if up and xvfb.poll() is None and lock_owner(n) == xvfb.pid:
            break
        xvfb.terminate()
        xvfb.wait(timeout=10)
        n += 1
    else:
        raise RuntimeError(f"no Xvfb would start (last tried :{n})")
    try:
        yield f":{n}"
    finally:
        xvfb.terminate()
        xvfb.wait(timeout=10)
