"""The ``motionlap`` command line, assembled from the layers' plug-ins.

The root parser knows only the core's commands (:mod:`motionlap.toolkit.commands`).
Every other layer contributes its own through the ``motionlap.commands``
entry-point group of ``pyproject.toml`` (the way pytest and flake8 find
plug-ins): each entry is a function ``register(subparsers)`` that adds its
subcommands and sets ``func`` on them. So the core never imports what sits
above it, and a new layer adds commands without touching this file.

Errors in the user's input print one line, ``motionlap: FILE:LINE: what was
expected``, and exit with status 2; no output file is created or changed.
"""
from __future__ import annotations

import argparse
import os
import sys
import warnings
from importlib.metadata import entry_points

from . import commands
from .errors import MotionlapError
from .inputs import ALLOW_OUTSIDE_ENV

COMMAND_GROUP = "motionlap.commands"


def plugin_registrars() -> list:
    """The ``register(subparsers)`` functions of the installed layers, by entry-point name."""
    found = []
    for ep in sorted(entry_points(group=COMMAND_GROUP), key=lambda e: e.name):
        try:
            found.append(ep.load())
        except ImportError as e:  # a broken layer must not take the others down
            print(f"motionlap: the {ep.name!r} commands are unavailable: {e}", file=sys.stderr)
    return found


def build_parser() -> argparse.ArgumentParser:
    """The root parser: the core's commands, then every layer's."""
    p = argparse.ArgumentParser(
        prog="motionlap",
        description="Edit motion-capture clips with the 3D+t motion Laplacian "
                    "(Le Naour, Courty, Gibet 2013).")
    p.add_argument("--allow-outside-files", action="store_true",
                   help="let a character's URIs name files outside its folder (refused by "
                        "default: a character cannot pull other files into an output)")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    commands.register(sub)
    for register in plugin_registrars():
        register(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    before = os.environ.get(ALLOW_OUTSIDE_ENV)
    if args.allow_outside_files:   # read where the files are opened (gltf_doc, batch's jobs)
        os.environ[ALLOW_OUTSIDE_ENV] = "1"
    try:
        # numpy's RuntimeWarnings (an overflow in a cast, a division by zero) would print lines
        # before the one an error gets: the inputs are checked and the results health-checked,
        # so they say nothing the command does not
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            return int(args.func(args) or 0)
    except MotionlapError as e:
        print(f"motionlap: {e.format()}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # `motionlap info clip | head`
        sys.stderr.close()
        return 0
    except OSError as e:     # the machine, not the input: a full disk, a lost mount...
        where = f"{e.filename}: " if e.filename else ""
        print(f"motionlap: {where}{e.strerror or e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("motionlap: interrupted", file=sys.stderr)
        return 130
    finally:   # for this command only (main() called in a loop, by tests, by a notebook)
        if before is None:
            os.environ.pop(ALLOW_OUTSIDE_ENV, None)
        else:
            os.environ[ALLOW_OUTSIDE_ENV] = before


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
