"""The packaging contract: console script, packages and extras declared in pyproject.toml."""
from __future__ import annotations

import sys

from motionlap.toolkit.paths import REPO_ROOT

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


EXTRAS = {
    "viewer": {"open3d>=0.18", "imageio-ffmpeg"},
    "skinning": {"libigl>=2.6.3", "trimesh>=4"},
    "fast": {"threadpoolctl>=3"},
    "bench": {"bvhio", "threadpoolctl>=3"},
    "test": {"pytest>=7", "bvhio", "threadpoolctl>=3"},
}


def test_pyproject_declares_cli_packages_and_extras():
    meta = tomllib.loads((REPO_ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    project = meta["project"]
    assert project["name"] == "motionlap"
    assert project["scripts"] == {"motionlap": "motionlap.toolkit.cli:main"}
    assert set(project["dependencies"]) == {"numpy>=1.24", "scipy>=1.10"}

    packages = meta["tool"]["setuptools"]["packages"]
    folders = meta["tool"]["setuptools"]["package-dir"]
    assert all(p == "motionlap" or p.startswith("motionlap.") for p in packages), packages
    assert set(packages) == set(folders), "every package mapped to its folder"
    assert set(folders.values()) >= {"motionlap", "toolkit", "skinning", "viewer", "evaluation",
                                     "batch"}
    for package in packages:
        assert (REPO_ROOT / folders[package] / "__init__.py").is_file(), package

    extras = {name: set(reqs) for name, reqs in project["optional-dependencies"].items()}
    for name, expected in EXTRAS.items():
        missing = expected - extras.get(name, set())
        assert not missing, f"extra [{name}] lacks {sorted(missing)}"
    union = set().union(*(extras[name] for name in EXTRAS))
    assert union <= extras["all"], f"extra [all] lacks {sorted(union - extras['all'])}"


def test_a_missing_extra_skips_here_and_fails_in_ci(monkeypatch):
    import pytest

    from helpers import (REQUIRE_EXTRAS_ENV, REQUIRE_SHARED_ENV, missing_shared, not_installed,
                         require_extra)

    not_installed(monkeypatch, "igl")
    monkeypatch.delenv(REQUIRE_EXTRAS_ENV, raising=False)
    with pytest.raises(pytest.skip.Exception, match=r"the \[skinning\] extra"):
        require_extra("igl", "skinning")
    monkeypatch.setenv(REQUIRE_EXTRAS_ENV, "1")
    with pytest.raises(pytest.fail.Exception, match="makes this an error"):
        require_extra("igl", "skinning")
    assert require_extra("numpy", "core") is sys.modules["numpy"]
    monkeypatch.setenv(REQUIRE_SHARED_ENV, "1")
    with pytest.raises(pytest.fail.Exception, match="makes this an error"):
        missing_shared("no such clip")
