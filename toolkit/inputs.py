"""Reading input files safely: regular files only, bounded sizes, strict text, sane numbers.

Every reader of a user's file (a clip, EDITS.json, SKELETON.json, a mesh
header) goes through :func:`read_bytes` or :func:`read_text`, so a FIFO, a
device (``/dev/zero``), a folder or a file larger than the stated maximum is
refused with one line naming it, before anything waits or grows.

The limits below are stated in the README ("Limits of the input"); each is
far beyond what real data needs and low enough that nothing downstream
overflows, recurses or runs for hours.
"""
from __future__ import annotations

import os
import stat

import numpy as np

from .errors import MotionlapError

#: Largest motion clip read (bytes): CMU's longest BVH is ~10 MB.
#: Set (to 1) by ``motionlap --allow-outside-files``: a URI may name a file outside the
#: folder of the file that names it (a character's buffers and images). Without it such a
#: URI is refused, so that a character cannot pull another file of the machine into an
#: output.
ALLOW_OUTSIDE_ENV = "MOTIONLAP_ALLOW_OUTSIDE_FILES"
MAX_CLIP_BYTES = 512 * 1024 ** 2
#: Largest JSON document read (EDITS.json, SKELETON.json, a joint map): 64 MB.
MAX_JSON_BYTES = 64 * 1024 ** 2
#: Largest magnitude of a length in file units (offsets, positions, position
#: channels, EDITS.json offsets, positions and distances) and of an angle in
#: degrees: a body of 1e6 units (1 km in millimetres) squared stays far inside
#: float64, so no normal matrix or SVD overflows.
MAX_ABS_VALUE = 1e6
#: Frame time range (seconds): 1 MHz capture up to one frame an hour.
MIN_FRAME_TIME = 1e-6
MAX_FRAME_TIME = 3600.0
#: Most joints in one skeleton (CMU: 31 + End Sites; the 3D+t graph and the
#: fit are linear in it, but a graph of many frames times this is large).
MAX_JOINTS = 10_000
#: Frames x joints of a clip sampled from keys (a glTF animation): its duration times its
#: key rate, checked before the samples are made (each is a 4x4 transform or more).
MAX_SAMPLED_KEYS = 2_000_000
#: Frames x joints of a clip read from text (BVH, AMC), checked from its header or its
#: line count before the frames are parsed: a 31-joint CMU take of 18 minutes at 120
#: frames/s. ``info`` on a BVH of 7.6 million peaked at 3.0 GB; at this, about 1.6 GB.
MAX_CLIP_SAMPLES = 4_000_000
#: Lines of an AMC (one per bone per frame), checked before a line is split: each is read
#: into Python strings to be checked (about 0.7 kB a line at the peak: 2 million lines,
#: 66,666 frames of CMU's 30 bones, 9 minutes at 120 frames/s, peaked at 1.5 GB).
MAX_AMC_LINES = 2_000_000
#: Most children of one joint. The solver's normal matrix holds L^T L, which
#: links every two neighbours of a vertex: a joint with k children costs k^2
#: entries per frame (a root with 3,000 children: 9 million per frame, gigabytes
#: to factor). Real skeletons have at most 5 (CMU's hips, chest, hands).
MAX_CHILDREN = 64
#: Deepest nesting of arrays and objects in a JSON document (EDITS.json needs 4).
MAX_JSON_DEPTH = 64


def _kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def check_regular_file(path: str | os.PathLike, max_bytes: int = MAX_CLIP_BYTES) -> None:
    """Refuse a path that is missing, not a regular file or larger than ``max_bytes``."""
    path = os.fspath(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise MotionlapError("no such file", path) from None
    except OSError as e:
        raise MotionlapError(f"cannot read: {e.strerror}", path) from None
    _check_stat(st, path, max_bytes)


def _check_stat(st: os.stat_result, path: str, max_bytes: int) -> None:
    if not stat.S_ISREG(st.st_mode):
        raise MotionlapError(f"is {_kind(st.st_mode)}: expected a regular file", path)
    if st.st_size > max_bytes:
        raise MotionlapError(f"the file has {st.st_size} bytes: expected at most {max_bytes} "
                             f"({max_bytes // 1024 ** 2} MB)", path)


def read_bytes(path: str | os.PathLike, max_bytes: int) -> bytes:
    """The contents of a regular file of at most ``max_bytes`` bytes.

    The file is opened without blocking (a FIFO swapped in after a check
    cannot make it wait) and checked on the open descriptor; at most
    ``max_bytes + 1`` bytes are ever read (a file that grows is refused).
    """
    path = os.fspath(path)
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0)
    try:
        fd = os.open(path, flags)
    except FileNotFoundError:
        raise MotionlapError("no such file", path) from None
    except OSError as e:
        raise MotionlapError(f"cannot read: {e.strerror}", path) from None
    try:
        _check_stat(os.fstat(fd), path, max_bytes)
        chunks, total = [], 0
        while total <= max_bytes:
            chunk = os.read(fd, min(1 << 24, max_bytes + 1 - total))
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
    except OSError as e:
        raise MotionlapError(f"cannot read: {e.strerror}", path) from None
    finally:
        os.close(fd)
    if total > max_bytes:
        raise MotionlapError(f"the file grew beyond {max_bytes} bytes while read", path)
    return b"".join(chunks)


def decode_text(raw: bytes, path: str, what: str) -> str:
    """UTF-8 text (a byte-order mark dropped); binary or another encoding is refused.

    ``what`` names the expected content for the message ("a BVH file").
    """
    nul = raw.find(b"\0")
    if nul >= 0:
        raise MotionlapError(f"binary data (a NUL byte): expected {what} as text", path,
                             raw.count(b"\n", 0, nul) + 1)
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise MotionlapError(
            f"not UTF-8 text (byte 0x{raw[e.start]:02x}): expected {what} in UTF-8 "
            "(re-save it as UTF-8)", path, raw.count(b"\n", 0, e.start) + 1) from None


def read_text(path: str | os.PathLike, max_bytes: int, what: str) -> str:
    """:func:`read_bytes` then :func:`decode_text`."""
    path = os.fspath(path)
    return decode_text(read_bytes(path, max_bytes), path, what)


#: A path (PATH.json, EDITS.json ``path``) has at most this many points.
MAX_PATH_POINTS = 100_000


def path_points(pts, fail) -> np.ndarray:
    """A path's ``points`` (a PATH.json's, or EDITS.json's ``"path"``) checked: a list of 2
    to :data:`MAX_PATH_POINTS` ``[x, y, z]`` finite numbers, (n, 3) float; ``fail(message)``
    raises for the first that is not."""
    if not isinstance(pts, list) or not 2 <= len(pts) <= MAX_PATH_POINTS:
        fail(f"points: expected a list of 2 to {MAX_PATH_POINTS:,} [x, y, z] points")
    for i, p in enumerate(pts):
        if not (isinstance(p, list) and len(p) == 3 and
                all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in p)):
            fail(f"points[{i}]: expected [x, y, z] numbers, found {str(p)[:40]}")
        if not all(np.isfinite(x) and abs(x) <= MAX_ABS_VALUE for x in p):
            fail(f"points[{i}]: expected finite numbers of magnitude at most {MAX_ABS_VALUE:g}")
    return np.asarray(pts, dtype=np.float64)
