"""Atomic output: write to a temporary file beside the target, then rename.

A failure at any point leaves the previous file (or no file) in place, never
a truncated one.
"""
from __future__ import annotations

import contextlib
import os
import tempfile
from typing import Iterator


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str | None = None) -> Iterator[str]:
    """Yield a temporary path; on success it replaces ``path`` atomically.

    Parameters
    ----------
    path : str or PathLike
        Final destination.
    suffix : str, optional
        Suffix of the temporary file (some writers pick the format from it);
        defaults to the suffix of ``path``.
    """
    path = os.fspath(path)
    directory = os.path.dirname(os.path.abspath(path))
    os.makedirs(directory, exist_ok=True)
    if suffix is None:
        suffix = os.path.splitext(path)[1]
    fd, tmp = tempfile.mkstemp(prefix=_temporary_prefix(path), suffix=suffix, dir=directory)
    os.close(fd)
    # mkstemp makes the file private (0600); give it the mode a plain open() would
    try:
        mode = os.stat(path).st_mode & 0o777
    except FileNotFoundError:
        umask = os.umask(0)
        os.umask(umask)
        mode = 0o666 & ~umask
    os.chmod(tmp, mode)
    try:
        yield tmp
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    with atomic_path(path) as tmp:
        with open(tmp, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(text)


def _temporary_prefix(path: str) -> str:
    return "." + os.path.basename(path) + "."


#: characters ``tempfile.mkstemp`` puts between the prefix and the suffix
TEMPORARY_RANDOM_CHARS = 8


def temporary_name_bytes(path: str | os.PathLike, suffix: str | None = None) -> int:
    """Length in bytes of the temporary file name :func:`atomic_path` makes for ``path``.

    The name is ``"." + basename + "." + random + suffix``; a file system
    refuses names over 255 bytes, so an output whose temporary name is longer
    cannot be written even when its own name fits.
    """
    path = os.fspath(path)
    if suffix is None:
        suffix = os.path.splitext(path)[1]
    return len(os.fsencode(_temporary_prefix(path) + "x" * TEMPORARY_RANDOM_CHARS + suffix))


def remove_stale_temporaries(path: str | os.PathLike) -> list[str]:
    """Delete the temporary files a killed writer of ``path`` left beside it; returns them.

    :func:`atomic_path` removes its temporary file on any error, but a process
    killed outright (SIGKILL, a lost worker) cannot. Only files named as
    :func:`atomic_path` names them are touched.
    """
    path = os.fspath(path)
    directory = os.path.dirname(os.path.abspath(path))
    prefix = _temporary_prefix(path)
    removed = []
    with contextlib.suppress(FileNotFoundError):
        for name in os.listdir(directory):
            if name.startswith(prefix):
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(os.path.join(directory, name))
                removed.append(os.path.join(directory, name))
    return removed
