"""JSON in and out: objects that remember their line (for errors), and strict output.

A document the user writes (EDITS.json, SKELETON.json) is read with
:func:`load_json_with_lines`, so an error can name its line; every JSON the
package writes goes through :func:`dumps` (numpy scalars and arrays as plain
numbers and lists, never NaN or Infinity).

Reading is linear in the document: one scan of its brackets outside strings
(refusing nesting deeper than :data:`~motionlap.toolkit.inputs.MAX_JSON_DEPTH` before
the parser could recurse) finds where each object starts; the C parser then
builds the objects, and the k-th object it completes is the one closed by
the k-th ``}`` of the scan. Integers of more than :data:`MAX_INT_DIGITS`
digits are read as floats (Python refuses to read integers of more than 4300
digits), so the readers' range checks name them.
"""
from __future__ import annotations

import json
import math
import os

import numpy as np

from .errors import MotionlapError
from .inputs import MAX_JSON_BYTES, MAX_JSON_DEPTH, read_text

#: longer integers are read as floats (then out of every stated range)
MAX_INT_DIGITS = 30


class _Located(dict):
    """A JSON object that remembers the line it starts on."""

    line: int = 0


def _parse_int(s: str):
    return int(s) if len(s) <= MAX_INT_DIGITS else float(s)


def _object_lines(text: str, max_depth: int) -> list[int]:
    """The line where each object starts, in the order the objects close (vectorised).

    Escapes are blanked first (``\\\\`` then ``\\"``, length kept), so every
    quote left opens or closes a string; a bracket is structural when an
    even number of quotes precede it. Unbalanced brackets (invalid JSON, the
    parser says where) give no lines.

    Raises
    ------
    MotionlapError
        (without a path) at the first bracket nested deeper than ``max_depth``.
    """
    raw = text.encode("utf-8", "surrogatepass").replace(b"\\\\", b"__").replace(b'\\"', b"__")
    b = np.frombuffer(raw, dtype=np.uint8)
    quote = b == ord('"')
    outside = (np.cumsum(quote) - quote) % 2 == 0
    opens = np.flatnonzero(((b == ord("[")) | (b == ord("{"))) & outside)
    closes = np.flatnonzero(((b == ord("]")) | (b == ord("}"))) & outside)
    newlines = np.flatnonzero(b == ord("\n"))
    pos = np.concatenate([opens, closes])
    step = np.concatenate([np.ones(len(opens), np.int64), -np.ones(len(closes), np.int64)])
    order = np.argsort(pos, kind="stable")
    pos, step = pos[order], step[order]
    depth = np.cumsum(step)
    if len(depth) and depth.max() > max_depth:
        at = int(pos[np.argmax(depth > max_depth)])
        raise MotionlapError(f"nested deeper than {max_depth} levels of arrays and objects: "
                             f"expected at most {max_depth}", None,
                             int(np.searchsorted(newlines, at)) + 1)
    if len(depth) == 0 or depth.min() < 0 or depth[-1] != 0:
        return []
    # an open and its close share a level; along one level they alternate
    level = np.where(step > 0, depth, depth + 1)
    by_level = np.lexsort((pos, level))
    pos_l, step_l = pos[by_level], step[by_level]
    close_k = np.flatnonzero(step_l < 0)
    if np.any(close_k == 0) or np.any(step_l[close_k - 1] < 0):
        return []
    open_at, close_at = pos_l[close_k - 1], pos_l[close_k]
    objects = b[close_at] == ord("}")
    open_at, close_at = open_at[objects], close_at[objects]
    open_at = open_at[np.argsort(close_at)]
    return (np.searchsorted(newlines, open_at) + 1).tolist()


def load_json_with_lines(text: str, max_depth: int = MAX_JSON_DEPTH):
    """Parse JSON; objects come back as dicts with a ``line`` attribute.

    Raises
    ------
    json.JSONDecodeError
        Invalid JSON.
    MotionlapError
        (without a path) nesting deeper than ``max_depth``, a duplicate key.
    """
    lines = _object_lines(text, max_depth)

    def parse(**options):
        todo = lines[::-1]
        pop = todo.pop

        def located(pairs):
            line = pop() if todo else None
            obj = _Located(pairs)
            if len(obj) != len(pairs):
                seen = set()
                for key, _ in pairs:
                    if key in seen:
                        raise MotionlapError(f"duplicate key {key!r}", None, line)
                    seen.add(key)
            obj.line = line
            return obj

        return json.loads(text, object_pairs_hook=located, **options)

    try:
        return parse()
    except json.JSONDecodeError:
        raise
    except ValueError:  # an integer beyond Python's digit limit: read long ones as floats
        return parse(parse_int=_parse_int)


def read_json_document(path, what: str = "a JSON document"):
    """A JSON file a command reads (EDITS.json, a joint map, JOBS.json), the one way.

    Read like every input (a regular file of at most :data:`MAX_JSON_BYTES`, never
    blocking, UTF-8 with or without a BOM), objects with their ``line``
    (:func:`load_json_with_lines`); every error names the file and its line.
    """
    path = os.fspath(path)
    text = read_text(path, MAX_JSON_BYTES, what)
    try:
        return load_json_with_lines(text)
    except json.JSONDecodeError as e:
        raise MotionlapError(f"invalid JSON: {e.msg}", path, e.lineno) from None
    except MotionlapError as e:
        raise MotionlapError(e.message, path, e.line) from None


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o).__name__)


def _finite(o):
    """``o`` with every non-finite float (NaN, infinities) replaced by None."""
    if isinstance(o, float):
        return o if math.isfinite(o) else None
    if isinstance(o, dict):
        return {k: _finite(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_finite(v) for v in o]
    if isinstance(o, (np.generic, np.ndarray)):
        return _finite(_json_default(o))
    return o


def dumps(obj) -> str:
    """``obj`` as indented JSON text ending in a newline; numpy values become numbers/lists.

    The output is strict JSON: a NaN or an infinity (a bug upstream: the
    readers and the solver refuse what would make one) is written ``null``.
    """
    try:
        text = json.dumps(obj, indent=2, default=_json_default, allow_nan=False)
    except ValueError:
        text = json.dumps(_finite(obj), indent=2, default=_json_default, allow_nan=False)
    return text + "\n"
