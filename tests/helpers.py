"""Small helpers shared by the tests (no data: data comes from conftest fixtures)."""
from __future__ import annotations

import importlib
import importlib.util
import json
import os
import sys
from pathlib import Path

import numpy as np

from motionlap.toolkit.paths import REPO_ROOT, SHARED_ENV

#: Set in CI (``.ci/run``): a missing ../shared file fails the test instead of skipping it.
REQUIRE_SHARED_ENV = "MOTIONLAP_REQUIRE_SHARED"
#: Set in CI: a missing or broken extra (open3d, libigl...) fails instead of skipping.
REQUIRE_EXTRAS_ENV = "MOTIONLAP_REQUIRE_EXTRAS"


def missing_shared(message: str) -> None:
    """Skip the test for want of ../shared data, or fail it when the data is required (CI)."""
    import pytest

    if os.environ.get(REQUIRE_SHARED_ENV) == "1":
        pytest.fail(f"{message} ({REQUIRE_SHARED_ENV}=1 makes this an error; "
                    f"{SHARED_ENV} sets the shared folder)", pytrace=False)
    pytest.skip(f"{message} ({SHARED_ENV} sets the shared folder)")


def shared_path(path: Path) -> Path:
    """``path`` (a file or folder of ../shared) when it exists, else :func:`missing_shared`."""
    if not path.exists():
        missing_shared(f"../shared has no {path}")
    return path


def not_installed(monkeypatch, top: str) -> None:
    """As if package ``top`` were not installed, its submodules too (``import_module`` returns
    a submodule another test imported without looking at its parent)."""
    for name in [n for n in sys.modules if n == top or n.startswith(top + ".")] + [top]:
        monkeypatch.setitem(sys.modules, name, None)


def require_tools(*tools: str, install: str) -> None:
    """Skip without these programs (``install`` says how to get them), fail so in CI
    (:data:`REQUIRE_EXTRAS_ENV`: the set-up installs them)."""
    import shutil

    import pytest

    missing = [t for t in tools if shutil.which(t) is None]
    if not missing:
        return
    message = f"missing {', '.join(missing)}: {install}"
    if os.environ.get(REQUIRE_EXTRAS_ENV) == "1":
        pytest.fail(f"{message} ({REQUIRE_EXTRAS_ENV}=1 makes this an error)", pytrace=False)
    pytest.skip(message)


def require_extra(module: str, extra: str):
    """The optional package a test needs, imported; a skip without it (saying which extra),
    a failure in CI (:data:`REQUIRE_EXTRAS_ENV`), where every extra is installed and a
    broken one must not turn a layer's tests into quiet skips. Works at module level."""
    import pytest

    try:
        return importlib.import_module(module)
    except ImportError as e:
        message = f"the [{extra}] extra is not installed ({module}: {e})"
        if os.environ.get(REQUIRE_EXTRAS_ENV) == "1":
            pytest.fail(f"{message} ({REQUIRE_EXTRAS_ENV}=1 makes this an error)",
                        pytrace=False)
        pytest.skip(message, allow_module_level=True)


def load_script(name: str):
    """A module of ``scripts/`` (not a package: the generators live beside their scripts)."""
    spec = importlib.util.spec_from_file_location(name, REPO_ROOT / "scripts" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


#: ``scripts/walkgen.py``: the procedural walk that makes ``data/walk.bvh``
walkgen = load_script("walkgen")


def bvhio_positions(path: Path, names: list[str], frames) -> np.ndarray:
    """World positions (len(frames), len(names), 3) from ``bvhio``, an independent BVH reader."""
    import bvhio

    root = bvhio.readAsHierarchy(str(path))
    by_name = {j.Name: j for j, _, _ in root.layout()}
    out = []
    for f in frames:
        root.loadPose(int(f))
        out.append([list(by_name[n].PositionWorld) for n in names])
    return np.array(out, dtype=np.float64)


def write_json(path: Path, doc) -> Path:
    path.write_text(json.dumps(doc, indent=1))
    return path


def check_retargeted(result, source, target, tolerance: float) -> None:
    """A one-character retarget: converged, same frames, and the written rotations
    reproduce the solved positions (within ``tolerance``) with the target's bone lengths."""
    from motionlap.toolkit.metrics import relative_distance_error

    assert result.report["rde"] <= 1e-4
    motion = result.motions[0]
    assert motion.num_frames == source.num_frames and motion.frame_time == source.frame_time
    P = motion.positions()
    assert relative_distance_error(P, target) < 1e-9
    assert np.abs(P - result.positions[0]).max() < tolerance


def check_contacts(report_char: dict, slack: float) -> None:
    """A retargeted character's foot joints during their source joint's contacts (its REPORT
    ``contacts``, per joint): each slides and rises no more than the source's, scaled, within
    ``slack``; ankles and toes both."""
    names = " ".join(report_char["contacts"]).lower()
    assert "foot" in names or "ankle" in names, report_char["contacts"].keys()
    assert "toe" in names, report_char["contacts"].keys()
    for joint, m in report_char["contacts"].items():
        src, ours = m["source_scaled"], m["retargeted"]
        assert m["contact_frames"] > 20, joint
        assert ours["travel"] <= src["travel"] + slack, (joint, m)
        assert ours["rise"] <= src["rise"] + slack, (joint, m)


def validator_or_skip():
    """:mod:`motionlap.skinning.validator`, installed; skip without node/npm, fail so in CI."""
    import pytest

    from motionlap.skinning import validator
    reason = validator.tools_available()
    required = os.environ.get("MOTIONLAP_REQUIRE_SHARED") == "1" or os.environ.get("CI")
    if reason:
        if required:
            pytest.fail(f"glTF validator needed in CI: {reason}", pytrace=False)
        pytest.skip(reason)
    try:
        validator.install()
    except Exception as e:  # no network, npm failure
        if required:
            raise
        pytest.skip(f"could not install gltf-validator with npm: {e}")
    return validator


# ------------------------------------------------------------------ mirror
def fitted_reflection(A, B):
    """The reflection (an improper orthogonal map and a shift) taking points A onto B best."""
    ca, cb = A.mean(0), B.mean(0)
    U, _, Vt = np.linalg.svd((A - ca).T @ (B - cb))
    d = -np.sign(np.linalg.det(Vt.T @ U.T))
    R = Vt.T @ np.diag([1.0, 1.0, d]) @ U.T
    return lambda X: (X - ca) @ R.T + cb


def reflected_input(m, Q):
    """The input with sides exchanged and reflected by the reflection that best takes its
    central joints (hips, spine, head: their own counterparts) onto the output's."""
    from motionlap.toolkit.mirror import mirror_pairs

    P, pairs = m.positions(), mirror_pairs(m.skeleton)
    central = np.flatnonzero(pairs == np.arange(len(pairs)))
    reflect = fitted_reflection(P[:, central].reshape(-1, 3), Q[:, central].reshape(-1, 3))
    return reflect(P[:, pairs])


def bone_angles(A, B, sk):
    par = sk.parents
    ch = np.flatnonzero((par >= 0) & (np.linalg.norm(sk.offsets, axis=1) > 1e-6))
    a, b = A[:, ch] - A[:, par[ch]], B[:, ch] - B[:, par[ch]]
    cos = (a * b).sum(-1) / np.linalg.norm(a, axis=-1) / np.linalg.norm(b, axis=-1)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


# ------------------------------------------------------------------ contacts
def run_extra_slides(original, edited, contacts, frames=None):
    """Per contact run (inside ``frames``, (first, last), when given): ``(joint, first, last,
    travel before, travel after)``, the horizontal (Y up) travel of the joint over the run."""
    out = []
    for col, s, e in contacts.runs():
        if frames is not None:
            s, e = max(s, frames[0]), min(e, frames[1])
        if e <= s:
            continue
        j = int(contacts.joints[col])
        before, after = (float(np.linalg.norm(np.diff(X[s:e + 1, j][:, [0, 2]], axis=0),
                                              axis=1).sum()) for X in (original, edited))
        out.append((j, s, e, before, after))
    return out
