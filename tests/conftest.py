"""Shared test fixtures: where the test data lives.

Real clips and meshes come from ``../shared`` beside the repository (never copied
into it). Set ``MOTIONLAP_SHARED`` to use another location. When the folder is
missing, tests that need it are skipped, or fail when ``MOTIONLAP_REQUIRE_SHARED=1``
(as in CI). Tests that use these fixtures get the ``shared`` marker automatically,
so ``pytest -m "not shared"`` runs the rest.

Fixtures: ``shared_dir``, ``mocap_dir``, ``meshes_dir``, ``characters_dir``, ``cmu_clip``
(a factory: ``cmu_clip("cmu_02_01_walk.bvh") -> Path``) and ``bundled_walk``
(``data/walk.bvh``).
"""
from __future__ import annotations

from pathlib import Path

import pytest

from helpers import missing_shared
from motionlap.toolkit.paths import BUNDLED_CLIP, REPO_ROOT, shared_dir as shared_location

SHARED_FIXTURES = {"shared_dir", "mocap_dir", "meshes_dir", "cmu_clip", "characters_dir"}


def _require_dir(path: Path) -> Path:
    if not path.is_dir():
        missing_shared(f"../shared not found: no folder {path}")
    return path


def pytest_collection_modifyitems(items):
    for item in items:
        if SHARED_FIXTURES.intersection(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.shared)


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    """The shared data folder: $MOTIONLAP_SHARED, else ../shared beside the repository."""
    return _require_dir(shared_location())


@pytest.fixture(scope="session")
def mocap_dir(shared_dir: Path) -> Path:
    """``shared/mocap``: BVH clips (CMU ...)."""
    return _require_dir(shared_dir / "mocap")


@pytest.fixture(scope="session")
def characters_dir(shared_dir: Path) -> Path:
    """``shared/characters``: rigged glTF/GLB/VRM characters (see its README)."""
    return _require_dir(shared_dir / "characters")


@pytest.fixture(scope="session")
def meshes_dir(shared_dir: Path) -> Path:
    """``shared/meshes``: character meshes and their SKELETON.json files."""
    return _require_dir(shared_dir / "meshes")


@pytest.fixture(scope="session")
def cmu_clip(mocap_dir: Path):
    """Factory: ``cmu_clip("cmu_02_01_walk.bvh")`` -> path of that clip in shared/mocap."""
    def get(name: str) -> Path:
        path = mocap_dir / name
        if not path.is_file():
            missing_shared(f"shared clip not found: {path} "
                           f"({len(list(mocap_dir.glob('*.bvh')))} .bvh files there)")
        return path
    return get


@pytest.fixture(scope="session")
def bundled_walk() -> Path:
    """``data/walk.bvh``: the clip the project generates and ships."""
    # committed with the code: its absence is a broken checkout, not a reason to skip
    assert BUNDLED_CLIP.is_file(), f"{BUNDLED_CLIP.relative_to(REPO_ROOT)} is missing"
    return BUNDLED_CLIP
