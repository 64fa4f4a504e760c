"""Set-up of the local cluster's worker processes (a Dask preload: ``dask_setup(worker)``).

Ctrl+C at the terminal reaches the whole process group: the workers would each
die with a traceback on stderr while the batch itself stops with one line. They
ignore it instead; the batch shuts them down as it stops.
"""
from __future__ import annotations

import signal
import threading


def dask_setup(worker) -> None:
    """Called by Dask in each worker process as it starts."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
