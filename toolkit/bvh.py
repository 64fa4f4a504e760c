"""BVH (Biovision hierarchy) reading and writing.

What real files contain and this reader handles: a channel layout and
rotation order per joint (they may differ inside one file), joints with 3
or 6 channels, End Sites, tabs, CRLF or mixed line ends, numbers with
exponents. The motion section is parsed in one vectorised pass; errors name
the file, the line and what was expected.

Hostile input is refused where it is read, with its line (limits in
:mod:`motionlap.toolkit.inputs`): a regular UTF-8 file (a BOM is dropped) of at most
``MAX_CLIP_BYTES``; ASCII numbers of magnitude at most ``MAX_ABS_VALUE``
(offsets and channel values); a frame time in ``[MIN_FRAME_TIME,
MAX_FRAME_TIME]`` seconds; each channel at most once per joint; at most
``MAX_JOINTS`` joints and ``MAX_CHILDREN`` children per joint. The hierarchy
is parsed and written with explicit stacks, so any depth works. ``Frames:
0`` reads (for ``info``); editing it is an error. ``Frame Time:`` may have
any blanks between its words (tabs, several spaces).

Position channels *replace* the joint's OFFSET (as Blender and most tools
read them); the root's OFFSET is kept in the skeleton for writing back.
"""
from __future__ import annotations

import io
import os
import re
import warnings

import numpy as np

from .atomic import write_text_atomic
from .errors import MotionlapError
from .inputs import (MAX_ABS_VALUE, MAX_CHILDREN, MAX_CLIP_BYTES, MAX_CLIP_SAMPLES,
                     MAX_FRAME_TIME, MAX_JOINTS, MIN_FRAME_TIME, decode_text, read_bytes)
from .rotations import axis_rotation, matrix_to_euler
from .skeleton import (POSITION_CHANNELS, ROTATION_CHANNELS, Motion, Skeleton,
                       end_site_name)

_KNOWN_CHANNELS = set(POSITION_CHANNELS) | set(ROTATION_CHANNELS)
# an ASCII decimal number (Python's float() would also take '1_0', '\u0663' or 'inf')
_NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
# the motion header, any blanks between its words
_FRAMES = re.compile(r"Frames\s*:(.*)")
_FRAME_TIME = re.compile(r"Frame\s+Time\s*:(.*)")


class _Tokens:
    """Whitespace tokens of the hierarchy section with their line numbers."""

    def __init__(self, lines: list[str], path: str):
        self.path = path
        self.items: list[tuple[str, int]] = []
        self.motion_line = None
        for n, line in enumerate(lines, start=1):
            words = line.split()
            if words and words[0] == "MOTION":
                self.motion_line = n
                break
            # braces glued to words ("Hips{") are their own tokens
            for w in words:
                while w:
                    if w[0] in "{}":
                        self.items.append((w[0], n))
                        w = w[1:]
                        continue
                    cut = min([i for i in (w.find("{"), w.find("}")) if i >= 0], default=len(w))
                    self.items.append((w[:cut], n))
                    w = w[cut:]
        self.pos = 0
        self.last_line = len(lines)

    def error(self, message: str, line: int | None = None) -> MotionlapError:
        if line is None:
            line = self.items[self.pos][1] if self.pos < len(self.items) else self.last_line
        return MotionlapError(message, self.path, line)

    def peek(self) -> str | None:
        return self.items[self.pos][0] if self.pos < len(self.items) else None

    def next(self, what: str) -> tuple[str, int]:
        if self.pos >= len(self.items):
            raise self.error(f"unexpected end of hierarchy: expected {what}")
        tok = self.items[self.pos]
        self.pos += 1
        return tok

    def expect(self, word: str) -> int:
        tok, line = self.next(repr(word))
        if tok != word:
            raise self.error(f"expected {word!r}, found {tok!r}", line)
        return line

    def number(self, what: str) -> float:
        tok, line = self.next(what)
        if not _NUMBER.fullmatch(tok):
            raise self.error(f"expected a number ({what}), found {tok!r}", line)
        value = float(tok)
        if not abs(value) <= MAX_ABS_VALUE:
            raise self.error(f"expected a number of magnitude at most {MAX_ABS_VALUE:g} "
                             f"({what}), found {tok!r}", line)
        return value


def _channel_list(tok: _Tokens) -> tuple[str, ...]:
    """The count and names after ``CHANNELS``."""
    count_tok, cline = tok.next("channel count")
    if not (count_tok.isascii() and count_tok.isdigit() and int(count_tok) <= 6):
        raise tok.error(f"expected a channel count 0..6, found {count_tok!r}", cline)
    chans = []
    for _ in range(int(count_tok)):
        c, l2 = tok.next("a channel name")
        if c not in _KNOWN_CHANNELS:
            raise tok.error(
                f"unknown channel {c!r}: expected one of {sorted(_KNOWN_CHANNELS)}", l2)
        if c in chans:
            raise tok.error(f"channel {c!r} is listed twice: expected each channel at most once",
                            l2)
        chans.append(c)
    return tuple(chans)


def _parse_hierarchy(tok: _Tokens):
    """The joints, depth first, with an explicit stack (no recursion: deep chains are fine)."""
    names, parents, offsets, channels, end = [], [], [], [], []
    n_ends: dict[int, int] = {}
    n_children: dict[int, int] = {}
    expected = "'OFFSET', 'CHANNELS', 'JOINT', 'End Site' or '}'"

    def open_joint(name: str, parent: int, is_end: bool, line: int) -> int:
        if len(names) >= MAX_JOINTS:
            raise tok.error(f"more than {MAX_JOINTS} joints: expected at most {MAX_JOINTS}",
                            line)
        tok.expect("{")
        if is_end:
            k = n_ends.get(parent, 0)
            n_ends[parent] = k + 1
            name = end_site_name(names, parents, end, parent, k)
        names.append(name)
        parents.append(parent)
        end.append(is_end)
        offsets.append(None)
        channels.append(())
        return len(names) - 1

    tok.expect("HIERARCHY")
    word, line = tok.next("'ROOT'")
    if word != "ROOT":
        raise tok.error(f"expected 'ROOT', found {word!r}", line)
    root, _ = tok.next("the root's name")
    stack = [open_joint(root, -1, False, line)]
    while stack:
        index = stack[-1]
        is_end = end[index]
        word, line = tok.next(expected)
        if word == "}":
            if offsets[index] is None:
                raise tok.error(f"joint {names[index]!r} has no OFFSET", line)
            stack.pop()
        elif word == "OFFSET":
            offsets[index] = [tok.number("OFFSET x"), tok.number("OFFSET y"),
                              tok.number("OFFSET z")]
        elif word == "CHANNELS":
            if is_end:
                raise tok.error("an End Site has no CHANNELS", line)
            channels[index] = _channel_list(tok)
        elif word in ("JOINT", "End"):
            if is_end:
                raise tok.error("an End Site cannot have children", line)
            n_children[index] = n_children.get(index, 0) + 1
            if n_children[index] > MAX_CHILDREN:
                raise tok.error(f"joint {names[index]!r} has more than {MAX_CHILDREN} children: "
                                f"expected at most {MAX_CHILDREN} (the editor's cost grows as "
                                "their square)", line)
            if word == "JOINT":
                child, _ = tok.next("a joint name")
                stack.append(open_joint(child, index, False, line))
            else:
                site, l2 = tok.next("'Site'")
                if site != "Site":
                    raise tok.error(f"expected 'End Site', found 'End {site}'", l2)
                stack.append(open_joint("", index, True, line))
        else:
            raise tok.error(f"expected {expected}, found {word!r}", line)
    if tok.peek() is not None:
        word, line = tok.next("MOTION")
        raise tok.error(f"expected 'MOTION' after the hierarchy, found {word!r}"
                        " (a second ROOT is not supported)", line)
    seen: set[str] = set()
    dup = {n for n in names if n in seen or seen.add(n)}
    if dup:
        raise tok.error(f"joint names must be unique, repeated: {sorted(dup)[:10]}", 1)
    return Skeleton(names, np.array(parents), np.array(offsets, dtype=np.float64), channels,
                    np.array(end))


def _header_value(line: str, key: str, path: str, n: int) -> str:
    m = (_FRAMES if key == "Frames:" else _FRAME_TIME).fullmatch(line.strip())
    if m is None:
        raise MotionlapError(f"expected '{key} ...', found {line.strip()[:40]!r}", path, n)
    return m.group(1).strip()


def _token_counts(data: bytes) -> tuple[np.ndarray, np.ndarray]:
    """Number of whitespace-separated tokens on each line, vectorised.

    Returns (counts per line, byte offset where each line starts).
    """
    b = np.frombuffer(data, dtype=np.uint8)
    if not len(b):
        return np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64)
    # bytes <= 32 are the separators here (space, tab, CR, LF, VT, FF)
    space = b <= 32
    token_start = np.flatnonzero(~space[1:] & space[:-1]) + 1
    if not space[0]:
        token_start = np.concatenate([[0], token_start])
    line_starts = np.concatenate([[0], np.flatnonzero(b == 10) + 1])
    line_starts = line_starts[line_starts < len(b)]
    line_of_token = np.searchsorted(line_starts, token_start, side="right") - 1
    counts = np.bincount(line_of_token, minlength=len(line_starts))
    return counts, line_starts


def read_bvh(path: str | os.PathLike, text: str | None = None) -> Motion:
    """Read a BVH file.

    Parameters
    ----------
    path : str or PathLike
        The file (its name is used in error messages).
    text : str, optional
        The file's contents, when already in memory.

    Returns
    -------
    Motion
        With ``source_channels`` (F, C) holding the values as read.

    Raises
    ------
    MotionlapError
        Naming the file and line for anything malformed: truncated files,
        wrong value counts, non-numbers, NaN or infinite values, unknown
        keywords or channels.
    """
    path = os.fspath(path)
    text = _read_text(path, text)
    lines_head, motion_at = _split_hierarchy(text)
    if not lines_head or not text.strip():
        raise MotionlapError("empty file: expected 'HIERARCHY'", path, 1)
    tok = _Tokens(lines_head, path)
    skeleton = _parse_hierarchy(tok)
    if motion_at < 0:
        raise MotionlapError("truncated file: expected 'MOTION' after the hierarchy", path,
                             len(lines_head))
    motion_line = tok.motion_line
    rest = text[motion_at:]
    n_frames, frame_time, head_end = _motion_header(rest, path, motion_line)
    first_data_line = motion_line + 3
    data = rest[head_end:] if head_end <= len(rest) else ""
    C = skeleton.num_channels()
    if n_frames * skeleton.num_joints > MAX_CLIP_SAMPLES:
        raise MotionlapError(f"{n_frames:,} frames of {skeleton.num_joints} joints: expected at "
                             f"most {MAX_CLIP_SAMPLES:,} frames x joints", path, motion_line + 1)
    values = _parse_motion_block(data, n_frames, C, path, first_data_line)
    return motion_from_channels(skeleton, values, frame_time)


def _read_text(path: str, text: str | None) -> str:
    """The file's text (read when not given), line ends made ``\\n``."""
    if text is None:
        text = decode_text(read_bytes(path, MAX_CLIP_BYTES), path, "a BVH file")
    elif text.startswith("\ufeff"):
        text = text[1:]
    return text.replace("\r\n", "\n").replace("\r", "\n")


def _split_hierarchy(text: str) -> tuple[list[str], int]:
    """The lines up to ``MOTION`` (included) and where the text after it starts (-1: none).

    Only the header goes line by line: the motion section is split off cheaply.
    """
    lines_head = []
    pos = 0
    motion_at = -1
    while pos < len(text):
        end = text.find("\n", pos)
        end = len(text) if end < 0 else end
        line = text[pos:end]
        lines_head.append(line)
        if line.split()[:1] == ["MOTION"]:
            motion_at = end + 1
            break
        pos = end + 1
    return lines_head, motion_at


def _motion_header(rest: str, path: str, motion_line: int) -> tuple[int, float, int]:
    """``Frames:`` and ``Frame Time:`` after ``MOTION`` (line ``motion_line``).

    Returns (frames, frame time, where the motion lines start in ``rest``).
    """
    head_end = 0
    header = []
    for _ in range(2):
        nl = rest.find("\n", head_end)
        if nl < 0 and head_end >= len(rest):
            raise MotionlapError("truncated file: expected 'Frames:' and 'Frame Time:'", path,
                                 motion_line + len(header) + 1)
        nl = len(rest) if nl < 0 else nl
        header.append(rest[head_end:nl])
        head_end = nl + 1
    n_frames_s = _header_value(header[0], "Frames:", path, motion_line + 1)
    frame_time_s = _header_value(header[1], "Frame Time:", path, motion_line + 2)
    if not (n_frames_s.isascii() and n_frames_s.isdigit() and len(n_frames_s) <= 12):
        raise MotionlapError(f"expected a whole number of frames, found {n_frames_s!r}", path,
                             motion_line + 1)
    n_frames = int(n_frames_s)
    frame_time = float(frame_time_s) if _NUMBER.fullmatch(frame_time_s) else float("nan")
    if not MIN_FRAME_TIME <= frame_time <= MAX_FRAME_TIME:
        raise MotionlapError(f"expected a frame time in seconds in [{MIN_FRAME_TIME:g}, "
                             f"{MAX_FRAME_TIME:g}], found {frame_time_s!r}", path,
                             motion_line + 2)
    return n_frames, frame_time, head_end


def _parse_motion_block(data: str, n_frames: int, C: int, path: str, first_line: int) -> np.ndarray:
    raw = data.encode("ascii", errors="replace")
    counts, starts = _token_counts(raw)
    nonblank = np.flatnonzero(counts > 0)
    bad = nonblank[counts[nonblank] != C]
    if bad.size:
        i = int(bad[0])
        raise MotionlapError(
            f"expected {C} values on this motion line (the CHANNELS add up to {C}), "
            f"found {int(counts[i])}", path, first_line + i)
    if nonblank.size != n_frames:
        if nonblank.size < n_frames:
            last = first_line + (int(nonblank[-1]) if nonblank.size else 0)
            raise MotionlapError(
                f"truncated file: 'Frames:' says {n_frames}, found {nonblank.size} motion lines",
                path, last)
        extra = int(nonblank[n_frames])
        raise MotionlapError(
            f"'Frames:' says {n_frames}, but motion line {n_frames + 1} follows", path,
            first_line + extra)
    if n_frames == 0:
        return np.zeros((0, C))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            flat = np.fromstring(data, dtype=np.float64, sep=" ")
        except ValueError:
            flat = np.zeros(0)
    if flat.size != n_frames * C:
        # Slow path, only to say where: the first token that is not a number.
        for k, i in enumerate(nonblank):
            s = int(starts[i])
            e = raw.find(b"\n", s)
            for t in raw[s:None if e < 0 else e].split():
                try:
                    float(t)
                except ValueError:
                    raise MotionlapError(
                        f"expected a number, found {t.decode('ascii', 'replace')!r}",
                        path, first_line + int(i)) from None
        raise MotionlapError("could not parse the motion values", path, first_line)
    values = flat.reshape(n_frames, C)
    sane = np.abs(values) <= MAX_ABS_VALUE  # False for NaN too
    if not sane.all():
        row = int(np.flatnonzero(~sane.all(axis=1))[0])
        raise MotionlapError(f"expected finite numbers of magnitude at most {MAX_ABS_VALUE:g}, "
                             f"found {values[row][~sane[row]][0]}", path,
                             first_line + int(nonblank[row]))
    return values


def channel_columns(skeleton: Skeleton) -> list[np.ndarray]:
    """Column indices of each joint's channels in a motion row."""
    cols, c = [], 0
    for ch in skeleton.channels:
        cols.append(np.arange(c, c + len(ch)))
        c += len(ch)
    return cols


def motion_from_channels(skeleton: Skeleton, values: np.ndarray, frame_time: float) -> Motion:
    """Build a Motion from raw channel values (F, C), BVH semantics."""
    F = values.shape[0]
    J = skeleton.num_joints
    rotations = np.zeros((F, J, 3, 3))
    rotations[:, :, [0, 1, 2], [0, 1, 2]] = 1.0
    translations = np.empty((F, J, 3))
    translations[:] = skeleton.offsets
    cols = channel_columns(skeleton)
    # group joints by their rotation channel layout so each group is one batch
    groups: dict[tuple, list[int]] = {}
    for j, ch in enumerate(skeleton.channels):
        rot = tuple((k, c[0]) for k, c in enumerate(ch) if c in ROTATION_CHANNELS)
        if rot:
            groups.setdefault(tuple(a for _, a in rot), []).append(j)
        for k, c in enumerate(ch):
            if c in POSITION_CHANNELS:
                translations[:, j, POSITION_CHANNELS.index(c)] = values[:, cols[j][k]]
    for axes, joints in groups.items():
        R = None
        for a_i, axis in enumerate(axes):
            idx = [cols[j][[k for k, c in enumerate(skeleton.channels[j])
                            if c in ROTATION_CHANNELS][a_i]] for j in joints]
            Ra = axis_rotation(axis, values[:, idx])
            R = Ra if R is None else R @ Ra
        rotations[:, joints] = R
    return Motion(skeleton, rotations, translations, float(frame_time), values.copy())


def motion_to_channels(motion: Motion) -> np.ndarray:
    """Channel values (F, C) that reproduce ``motion`` in its BVH layout.

    Euler triples are chosen closest to ``motion.source_channels`` when it
    has the same shape (so unchanged joints keep their exact source values
    and edited ones stay continuous with them), else continuous in time.
    """
    sk = motion.skeleton
    F = motion.num_frames
    C = sk.num_channels()
    out = np.zeros((F, C))
    cols = channel_columns(sk)
    src = motion.source_channels
    if src is not None and src.shape != (F, C):
        src = None
    for j, ch in enumerate(sk.channels):
        if not ch:
            continue
        rot_k = [k for k, c in enumerate(ch) if c in ROTATION_CHANNELS]
        if rot_k:
            order = "".join(ch[k][0] for k in rot_k)
            if len(order) != 3 or len(set(order)) != 3:
                raise MotionlapError(
                    f"cannot write joint {sk.names[j]!r}: rotation channels {order!r} are not a "
                    "Tait-Bryan triple")
            rot_cols = cols[j][rot_k]
            if src is not None:
                out[:, rot_cols] = matrix_to_euler(motion.rotations[:, j], order,
                                                   reference=src[:, rot_cols])
            else:
                out[:, rot_cols] = _continuous_euler(motion.rotations[:, j], order)
        for k, c in enumerate(ch):
            if c in POSITION_CHANNELS:
                out[:, cols[j][k]] = motion.translations[:, j, POSITION_CHANNELS.index(c)]
    if src is not None:
        # keep the source's exact numbers where the rotation did not change
        same = np.abs(out - src) < 5e-7
        out[same] = src[same]
    return out


def _continuous_euler(R: np.ndarray, order: str) -> np.ndarray:
    angles = matrix_to_euler(R, order)
    for f in range(1, len(angles)):
        angles[f] = matrix_to_euler(R[f], order, reference=angles[f - 1])
    return angles


def _fmt(x: float) -> str:
    s = f"{x:.6f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def bvh_text(motion: Motion, precision: int = 6) -> str:
    """The BVH file text for ``motion`` (same hierarchy, channels and orders)."""
    sk = motion.skeleton
    out = io.StringIO()
    out.write("HIERARCHY\n")
    children = sk.child_lists()

    # depth first with an explicit stack (a deep chain must not hit the recursion limit):
    # (joint, depth) opens a joint, (~depth, None) closes one
    stack: list[tuple[int, int | None]] = [(0, 0)]
    order = []        # the joints as the hierarchy lists them: the channel columns follow it
    while stack:
        j, depth = stack.pop()
        if depth is None:
            out.write("\t" * ~j + "}\n")
            continue
        order.append(j)
        ind = "\t" * depth
        if sk.end_site[j]:
            out.write(f"{ind}End Site\n")
        elif sk.parents[j] < 0:
            out.write(f"{ind}ROOT {sk.names[j]}\n")
        else:
            out.write(f"{ind}JOINT {sk.names[j]}\n")
        out.write(f"{ind}{{\n")
        out.write(f"{ind}\tOFFSET " + " ".join(_fmt(v) for v in sk.offsets[j]) + "\n")
        if not sk.end_site[j]:
            ch = sk.channels[j]
            out.write(f"{ind}\tCHANNELS {len(ch)}" + "".join(" " + c for c in ch) + "\n")
        stack.append((~depth, None))
        stack.extend((c, depth + 1) for c in reversed(children[j]))

    values = motion_to_channels(motion)
    # motion_to_channels gives the joints' columns in joint order; a skeleton whose joints
    # are not in depth-first order (a glTF rig's, by depth) is written as listed above
    start = np.concatenate([[0], np.cumsum([len(c) for c in sk.channels])])
    columns = np.concatenate([np.arange(start[j], start[j + 1]) for j in order]
                             + [np.zeros(0, dtype=np.int64)]).astype(np.int64)
    values = values[:, columns]
    out.write("MOTION\n")
    out.write(f"Frames: {motion.num_frames}\n")
    out.write(f"Frame Time: {motion.frame_time:.7g}\n")
    values = np.where(np.abs(values) < 0.5 * 10.0 ** -precision, 0.0, values)
    np.savetxt(out, values, fmt=f"%.{precision}f", delimiter=" ")
    return out.getvalue()


def write_bvh(path: str | os.PathLike, motion: Motion, precision: int = 6) -> None:
    """Write ``motion`` as BVH, atomically (temporary file, then rename)."""
    write_text_atomic(path, bvh_text(motion, precision))
