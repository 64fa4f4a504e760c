"""One ``load``/``write`` for motions and the outputs of every command.

Readers and writers are found by file extension in :data:`READERS` and
:data:`WRITERS` (``".ext": "module:function"``, imported when used): adding a
format is one module plus one line in each table. Outputs are written as a
set (:func:`write_outputs`): each to a temporary file beside its destination,
then all renamed at the end, so a failure leaves every output as it was.
"""
from __future__ import annotations

import contextlib
import importlib
import inspect
import os

import numpy as np

from .atomic import atomic_path
from .errors import MotionlapError
from .skeleton import Motion

#: extension -> ``"module:function(path, **options) -> Motion"``; the layers above add
#: theirs through the ``motionlap.readers`` entry points (name: the extension without
#: its dot), so a glTF clip is read by the skinning layer without the core naming it
READERS = {".bvh": "motionlap.toolkit.bvh:read_bvh", ".amc": "motionlap.toolkit.asfamc:read_amc"}
READER_GROUP = "motionlap.readers"
#: what the readers accept beyond the path (``--asf``, ``--animation``), by option name
CLIP_OPTIONS = {"asf": "the .asf skeleton of an .amc clip (default: the subject's .asf "
                       "beside it, 11_01.amc -> 11.asf)",
                "animation": "the animation to read from a glTF clip, or the take of an FBX "
                             "(or CLIP.glb#NAME, CLIP.fbx#TAKE)"}
#: other spellings of the clip options on the command line
CLIP_OPTION_ALIASES = {"animation": ("--take",)}
#: extension -> ``"module:function(path) -> [paths]"``: the files an input brings with it
#: (a ``.gltf``'s buffers and images, an ``.amc``'s ``.asf``), inputs too for the output
#: rule; the layers add theirs through the ``motionlap.companions`` entry points
COMPANIONS = {".amc": "motionlap.toolkit.asfamc:amc_companions"}
COMPANION_GROUP = "motionlap.companions"
#: extension -> "module:function(motion) -> str" (the file's text)
WRITERS = {".bvh": "motionlap.toolkit.bvh:bvh_text"}


def readers() -> dict:
    """:data:`READERS` and every installed layer's readers (``motionlap.readers``)."""
    from importlib.metadata import entry_points

    table = dict(READERS)
    for ep in entry_points(group=READER_GROUP):
        table.setdefault("." + ep.name.lower(), ep.value)
    return table


def companions() -> dict:
    """:data:`COMPANIONS` and every installed layer's (``motionlap.companions``)."""
    from importlib.metadata import entry_points

    table = dict(COMPANIONS)
    for ep in entry_points(group=COMPANION_GROUP):
        table.setdefault("." + ep.name.lower(), ep.value)
    return table


def input_files(inputs) -> list[str]:
    """Every file the inputs stand for: each path (``CLIP.glb#NAME`` is ``CLIP.glb``) and the
    files it brings with it (:func:`companions`), once each."""
    table, out = None, []
    paths = dict.fromkeys(split_fragment(os.fspath(p))[0] for p in inputs
                          if p is not None and os.fspath(p) != "")
    for path in paths:       # each file once: a batch names one character in many jobs
        out.append(path)
        ext = os.path.splitext(path)[1].lower()
        if os.path.isfile(path):
            table = companions() if table is None else table
            if ext in table:
                module, name = table[ext].split(":")
                out += getattr(importlib.import_module(module), name)(path)
    return list(dict.fromkeys(out))


def parse_frames(text: str | None, num_frames: int) -> tuple[int, int] | None:
    """``--frames FIRST:LAST`` (0-based, inclusive) checked against the clip; None if absent."""
    if text is None:
        return None
    try:
        a, b = (int(x) for x in text.split(":"))
    except ValueError:
        raise MotionlapError(f"--frames: expected FIRST:LAST, found {text!r}") from None
    if not 0 <= a <= b < num_frames:
        raise MotionlapError(f"--frames: expected 0 <= first <= last < {num_frames}, "
                             f"found {a}:{b}")
    return a, b


#: The help of every command's ``--scale``.
SCALE_HELP = "multiply lengths by this on reading (CMU units to metres: 0.056444)"


def add_clip_options(parser) -> None:
    """Add ``--asf`` and ``--animation`` (:data:`CLIP_OPTIONS`) to a command that reads clips."""
    for name, text in CLIP_OPTIONS.items():
        parser.add_argument(f"--{name}", *CLIP_OPTION_ALIASES.get(name, ()), dest=name,
                            help=text)


def clip_options(args) -> dict:
    """The clip options a command was given: ``{name: value}`` (those not given left out)."""
    return {k: getattr(args, k) for k in CLIP_OPTIONS if getattr(args, k, None) is not None}


def split_fragment(path: str) -> tuple[str, str | None]:
    """``CLIP.glb#NAME`` -> ``("CLIP.glb", "NAME")`` (a file really named so is kept whole)."""
    if "#" in path and not os.path.exists(path):
        head, _, name = path.rpartition("#")
        if os.path.splitext(head)[1].lower() in readers():
            return head, name
    return path, None


def _resolve(table: dict, path: str, what: str):
    ext = os.path.splitext(path)[1].lower()
    if ext not in table:
        raise MotionlapError(f"cannot {what} '{ext or path}' files: expected one of "
                             f"{sorted(table)}", path)
    module, name = table[ext].split(":")
    return getattr(importlib.import_module(module), name)


def load_motion(path: str | os.PathLike, scale: float = 1.0, **options) -> Motion:
    """Read a motion file, lengths multiplied by ``scale`` (an explicit unit change).

    Parameters
    ----------
    path : str or PathLike
        A clip in a format of :func:`readers` (BVH, ASF/AMC, glTF with the
        skinning layer); ``CLIP.glb#NAME`` names a glTF animation.
    scale : float
        Multiplies every length (CMU units to metres: 0.056444).
    **options
        :data:`CLIP_OPTIONS` for the readers that take them (``asf=`` for an
        ``.amc``, ``animation=`` for a glTF clip); None values are ignored.

    Returns
    -------
    Motion
    """
    from .inputs import MAX_ABS_VALUE, check_regular_file

    if not (np.isfinite(scale) and 1 / MAX_ABS_VALUE <= scale <= MAX_ABS_VALUE):
        raise MotionlapError(f"scale must be a number from {1 / MAX_ABS_VALUE:g} to "
                             f"{MAX_ABS_VALUE:g}, got {scale}")
    path, fragment = split_fragment(os.fspath(path))
    options = {k: v for k, v in options.items() if v is not None}
    if fragment is not None:
        options.setdefault("animation", fragment)
    check_regular_file(path)  # first: a device or a FIFO is named as such, whatever its name
    reader = _resolve(readers(), path, "read")
    accepted = inspect.signature(reader).parameters
    for name in options:
        if name not in accepted:
            raise MotionlapError(f"{name} does not apply to "
                                 f"{os.path.splitext(path)[1] or 'these'} files", path)
    motion = reader(path, **options)
    if scale == 1.0:
        return motion
    scaled = motion.scaled(scale)
    largest = float(np.abs(scaled.translations).max(initial=0.0))
    if largest > MAX_ABS_VALUE:
        raise MotionlapError(f"scale {scale:g} makes lengths of {largest:.3g}: expected at "
                             f"most {MAX_ABS_VALUE:g} (is the scale inverted?)", path)
    return scaled


def write_outputs(outputs: list[tuple[str, object]]) -> None:
    """Write several outputs atomically as a set.

    Parameters
    ----------
    outputs : list of (path, payload)
        ``str``: text (UTF-8, ``\\n`` line ends); ``bytes``: as they are;
        ``dict``: arrays saved as a compressed ``.npz``; :class:`Motion`: a
        clip in the format of the path's extension (:data:`WRITERS`); a
        callable: called with the open binary file and writes it (large
        payloads written as they are made, an uncompressed ``.npz``).

    Raises
    ------
    MotionlapError
        An output could not be written (disk full, permissions...): names its
        path; no output is changed (every temporary file is removed).
    """
    with contextlib.ExitStack() as stack:
        for path, payload in outputs:
            if isinstance(payload, Motion):
                payload = _resolve(WRITERS, os.fspath(path), "write")(payload)
            tmp = stack.enter_context(_naming_errors(path, atomic_path(path)))
            if isinstance(payload, str):
                with open(tmp, "w", encoding="utf-8", newline="\n") as fh:
                    fh.write(payload)
            elif isinstance(payload, bytes):
                with open(tmp, "wb") as fh:
                    fh.write(payload)
            elif isinstance(payload, dict):
                with open(tmp, "wb") as fh:
                    np.savez_compressed(fh, **payload)
            elif callable(payload):
                with open(tmp, "wb") as fh:
                    payload(fh)
            else:
                raise TypeError(f"cannot write a {type(payload).__name__} to {path}")


@contextlib.contextmanager
def _naming_errors(path, context):
    """``context``, its OSError (while writing or renaming) a MotionlapError naming ``path``."""
    try:
        with context as value:
            yield value
    except OSError as e:
        raise MotionlapError(f"cannot write this file: {e.strerror or e}", path) from None


#: the longest file name most file systems take (ext4, XFS, btrfs, APFS, NTFS)
NAME_MAX = 255


def _identity(path: str) -> tuple[str, tuple[int, int] | None]:
    """The resolved path and, when it exists, its (device, inode): the same file however named."""
    real = os.path.realpath(path)
    try:
        st = os.stat(path)
        return real, (st.st_dev, st.st_ino)
    except OSError:
        return real, None


def _same(a: tuple, b: tuple) -> bool:
    return a[0] == b[0] or (a[1] is not None and a[1] == b[1])


def _check_writable_folder(folder: str, flag: str, path: str) -> None:
    if not os.path.exists(folder):
        raise MotionlapError(f"{flag}: the folder {folder} does not exist: expected an "
                             "existing folder", path)
    if not os.path.isdir(folder):
        raise MotionlapError(f"{flag}: {folder} is not a folder: expected an existing folder",
                             path)
    if not os.access(folder, os.W_OK | os.X_OK):
        raise MotionlapError(f"{flag}: the folder {folder} is not writable: expected a "
                             "folder you can write in", path)


def _check_one_output(path: str, flag: str, suffix: str | None, make_folders: bool) -> None:
    from .atomic import temporary_name_bytes

    if path == "":
        raise MotionlapError(f"{flag}: the file name is empty: expected a file name", "''")
    if path.endswith(os.sep) or (os.altsep and path.endswith(os.altsep)):
        raise MotionlapError(f"{flag}: ends in {path[-1]!r}: expected a file name, not a folder",
                             path)
    if os.path.isdir(path):
        raise MotionlapError(f"{flag}: is a folder: expected a file name", path)
    folder = os.path.dirname(os.path.abspath(path))
    if make_folders:  # made before writing: its first existing parent must take it
        while not os.path.exists(folder):
            folder = os.path.dirname(folder)
    _check_writable_folder(folder, flag, path)
    if os.path.lexists(path) and not os.path.isfile(path):
        raise MotionlapError(f"{flag}: exists and is not a regular file: expected a file name",
                             path)
    if os.path.exists(path) and not os.access(path, os.W_OK):
        raise MotionlapError(f"{flag}: the file is read-only: expected a file you can write",
                             path)
    n = temporary_name_bytes(path, suffix)
    if n > NAME_MAX:
        raise MotionlapError(
            f"{flag}: the file name is too long: its temporary name would be {n} bytes; "
            f"expected a name of at most {len(os.fsencode(os.path.basename(path))) - n + NAME_MAX}"
            " bytes", path)


def check_outputs(outputs: list[tuple[str | None, str]],
                  inputs: list[str | os.PathLike | None] = (),
                  make_folders: bool = False) -> None:
    """The output rule, before any work: every output can be written and overwrites nothing read.

    Each output (None: not asked for) must be a non-empty file name not
    ending in a path separator, not a folder, in an existing folder that is
    writable, with a name short enough for its temporary file
    (:func:`motionlap.toolkit.atomic.temporary_name_bytes`, at most 255 bytes); and it
    must not be an input or another output: compared by resolved path, and by
    device and inode when the file exists (symbolic and hard links).

    Parameters
    ----------
    outputs : list of (path, flag) or (path, flag, suffix)
        The files a command will write, with the option that gave each (for
        the message: ``-o``, ``--report``...); ``suffix``: that of its
        temporary file when not the path's own.
    inputs : list of path
        The files it reads (None: not given).
    make_folders : bool
        The caller makes the outputs' missing folders (``batch``: OUT/<target>/):
        then the first existing parent of each must be a writable folder.

    Raises
    ------
    MotionlapError
        ``PATH: FLAG: what was expected``, for the first output that breaks the rule.
    """
    known_inputs = [(p, _identity(p)) for p in input_files(inputs)]
    seen: list[tuple[str, str, tuple]] = []
    for entry in outputs:
        path, flag = entry[0], entry[1]
        suffix = entry[2] if len(entry) > 2 else None
        if path is None:
            continue
        path = os.fspath(path)
        _check_one_output(path, flag, suffix, make_folders)
        ident = _identity(path)
        for name, other in known_inputs:
            if _same(ident, other):
                raise MotionlapError(f"{flag}: the output is an input ({name}): expected "
                                     "another file name (an output never overwrites an input)",
                                     path)
        for name, other_flag, other in seen:
            if _same(ident, other):
                raise MotionlapError(f"{flag}: is also the {other_flag} output {name}: expected "
                                     "a different file for each output", path)
        seen.append((path, flag, ident))


def check_output_folder(folder: str | None, flag: str,
                        inputs: list[str | os.PathLike | None] = (),
                        names: list[str] | None = None) -> None:
    """An output folder, created when missing: not a file, writable, no input among its outputs.

    Parameters
    ----------
    folder : str or None
        The folder (None: not asked for).
    flag : str
        Its option, for the message.
    inputs : list of path
        The files the command reads: none may be the folder or a file the
        command will write in it.
    names : list of str, optional
        The names of the files written in the folder (default: any file in it
        counts as written).
    """
    if folder is None:
        return
    folder = os.fspath(folder)
    if folder == "":
        raise MotionlapError(f"{flag}: the folder name is empty: expected a folder", "''")
    if os.path.exists(folder) and not os.path.isdir(folder):
        raise MotionlapError(f"{flag}: is a file: expected a folder", folder)
    existing = os.path.abspath(folder)
    while not os.path.exists(existing):  # created when missing: its first existing parent
        existing = os.path.dirname(existing)
    _check_writable_folder(existing, flag, folder)
    real = os.path.realpath(folder)
    written = None if names is None else [_identity(os.path.join(folder, n)) for n in names]
    for p in input_files(inputs):
        ident = _identity(p)
        if ident[0] == real:
            raise MotionlapError(f"{flag}: is the input {p}: expected another folder", folder)
        if (os.path.dirname(ident[0]) == real if written is None
                else any(_same(ident, w) for w in written)):
            raise MotionlapError(f"{flag}: would overwrite the input {p}: expected another "
                                 "folder", folder)
