"""JSON in and out: objects that remember their line (for errors), and strict output.

A document the user writes (EDITS.json) is read with
:func:`load_json_with_lines`, so an error can name its line; every JSON the
package writes goes through :func:`dumps` (numpy scalars and arrays as plain
numbers and lists).
"""
from __future__ import annotations

import json
import json.decoder
import json.scanner

import numpy as np

from .errors import MotionlapError


class _Located(dict):
    """A JSON object that remembers the line it starts on."""

    line: int = 0


def _parse_object_with_line(s_and_end, strict, scan_once, object_hook, object_pairs_hook,
                            memo=None, _w=json.decoder.WHITESPACE.match,
                            _ws=json.decoder.WHITESPACE_STR):
    s, end = s_and_end
    line = s.count("\n", 0, end) + 1
    pairs, end = json.decoder.JSONObject(s_and_end, strict, scan_once, None, lambda p: p, memo)
    seen = set()
    for k, _ in pairs:
        if k in seen:
            raise MotionlapError(f"duplicate key {k!r}", None, line)
        seen.add(k)
    obj = _Located(pairs)
    obj.line = line
    return obj, end


def load_json_with_lines(text: str):
    """Parse JSON; objects come back as dicts with a ``line`` attribute."""
    decoder = json.JSONDecoder()
    decoder.parse_object = _parse_object_with_line
    decoder.scan_once = json.scanner.py_make_scanner(decoder)
    return decoder.decode(text)


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o).__name__)


def dumps(obj) -> str:
    """``obj`` as indented JSON text ending in a newline; numpy values become numbers/lists."""
    return json.dumps(obj, indent=2, default=_json_default) + "\n"
