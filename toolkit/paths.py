"""Where things live on disk: the project's own data, the shared test data, the cache.

One place for every default location, so a new command or test never spells a
path again. Each can be overridden by an environment variable.
"""
from __future__ import annotations

import os
from pathlib import Path

#: The checkout (``toolkit/..``): ``data/`` holds what the project generates and ships.
REPO_ROOT = Path(__file__).resolve().parent.parent
DATA_DIR = REPO_ROOT / "data"
BUNDLED_CLIP = DATA_DIR / "walk.bvh"

SHARED_ENV = "MOTIONLAP_SHARED"


def shared_dir() -> Path:
    """The shared data folder (CMU clips, meshes, characters): ``$MOTIONLAP_SHARED``, else
    ``../shared`` beside the checkout. It may not exist (a user's install has none)."""
    env = os.environ.get(SHARED_ENV)
    return Path(env).expanduser().resolve() if env else REPO_ROOT.parent / "shared"


def shared_file(*parts: str) -> Path | None:
    """``shared_dir()/parts...`` when that file exists, else None."""
    path = shared_dir().joinpath(*parts)
    return path if path.is_file() else None


def cache_dir(*parts: str) -> Path:
    """``$XDG_CACHE_HOME/motionlap/parts...`` (default ``~/.cache/motionlap``); not created."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base, "motionlap", *parts)
