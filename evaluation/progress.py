"""Progress lines of the long evaluation runs, on stderr (stdout carries the results)."""
from __future__ import annotations

import sys
import time


def progress(message: str) -> None:
    """One progress line on stderr, with the time of day."""
    print(f"[{time.strftime('%H:%M:%S')}] {message}", file=sys.stderr, flush=True)
