"""One error type for everything the user can get wrong.

The CLI catches :class:`MotionlapError`, prints ``file:line: message`` on one
line and exits with status 2; library users catch it like any exception.
"""
from __future__ import annotations

import os


class MotionlapError(Exception):
    """Bad input: a file, the line in it (when known) and what was expected.

    Parameters
    ----------
    message : str
        What was wrong and what was expected instead.
    path : str or os.PathLike, optional
        The file that holds the problem.
    line : int, optional
        1-based line number in ``path``.
    """

    def __init__(self, message: str, path: str | os.PathLike | None = None,
                 line: int | None = None):
        self.message = message
        self.path = None if path is None else os.fspath(path)
        self.line = line
        super().__init__(self.format())

    def format(self) -> str:
        where = ""
        if self.path is not None:
            where = self.path + (f":{self.line}" if self.line is not None else "") + ": "
        elif self.line is not None:
            where = f"line {self.line}: "
        return where + self.message


class MissingDependency(MotionlapError):
    """An optional package (an extra) is needed for this feature."""

    def __init__(self, package: str, extra: str, feature: str):
        super().__init__(
            f"{feature} needs the Python package '{package}': "
            f"pip install 'motionlap[{extra}]'")
