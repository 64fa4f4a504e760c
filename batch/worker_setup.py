"""Set-up of the local cluster's worker processes (a Dask preload: ``dask_setup(worker)``).

Ctrl+C at the terminal reaches the whole process group: the workers would each
die with a traceback on stderr while the batch itself stops with one line. They
keep running instead, and stop logging: the batch shuts them down as it stops,
and a worker that loses its scheduler first would log the lost heartbeat with a
traceback of its own.
"""
from __future__ import annotations

import logging
import signal
import threading


def _on_interrupt(signum, frame) -> None:
    """Ctrl+C in a worker: no traceback, and silence while the batch shuts it down."""
    for name in ("distributed", "tornado", "asyncio"):
        logging.getLogger(name).setLevel(logging.CRITICAL + 1)


def dask_setup(worker) -> None:
    """Called by Dask in each worker process as it starts."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, _on_interrupt)
