"""Optional packages: one helper imports every extra and says what to install."""
import numpy as np
import pytest

from helpers import not_installed
from motionlap.toolkit.errors import EXTRA_OF, MissingDependency, optional_import


def test_an_installed_package_is_imported():
    assert optional_import("numpy", "arrays") is np
    assert optional_import("numpy.linalg", "arrays") is np.linalg


def test_a_missing_package_names_itself_and_its_extra(monkeypatch):
    not_installed(monkeypatch, "igl")
    with pytest.raises(MissingDependency) as e:
        optional_import("igl.copyleft.tetgen", "tet meshing")
    assert e.value.message == ("tet meshing needs the Python package 'libigl': "
                               "pip install 'motionlap[skinning]'")
    not_installed(monkeypatch, "PIL")
    with pytest.raises(MissingDependency, match=r"'pillow': pip install 'motionlap\[viewer\]'"):
        optional_import("PIL.Image", "textures")


def test_every_extra_named_is_one_pyproject_declares():
    from motionlap.toolkit.paths import REPO_ROOT

    text = (REPO_ROOT / "pyproject.toml").read_text()
    for extra in set(EXTRA_OF.values()):
        assert f"\n{extra} = [" in text, extra
