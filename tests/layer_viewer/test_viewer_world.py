"""What the viewer draws of the world (plain arrays), the window size it picks for its
renderer, and the panel's lines about both."""
import types

import numpy as np
import pytest

import motionlap.viewer._open3d as o
from motionlap.toolkit.errors import MotionlapError
from motionlap.viewer import scene as sc
from motionlap.viewer.cli import parse_size


def test_ground_grid_lies_at_the_height_and_covers_the_points():
    rng = np.random.default_rng(1)
    pts = rng.uniform([-3.0, 0.0, 5.0], [4.0, 2.0, 9.5], size=(200, 3))
    verts, lines = sc.ground_grid(pts, -0.25, spacing=0.5, margin=0.3)
    assert np.allclose(verts[:, 1], -0.25)
    ends = verts[lines]                                        # (k, 2, 3)
    d = ends[:, 1] - ends[:, 0]
    # every line runs along x or along z, on a multiple of the spacing
    along_x, along_z = np.abs(d[:, 2]) < 1e-12, np.abs(d[:, 0]) < 1e-12
    assert (along_x ^ along_z).all()
    assert np.allclose(np.mod(ends[along_x][:, 0, 2] / 0.5 + 1e-9, 1), 0, atol=1e-6)
    assert np.allclose(np.mod(ends[along_z][:, 0, 0] / 0.5 + 1e-9, 1), 0, atol=1e-6)
    lo, hi = verts.min(0), verts.max(0)
    assert lo[0] <= pts[:, 0].min() - 0.3 and hi[0] >= pts[:, 0].max() + 0.3
    assert lo[2] <= pts[:, 2].min() - 0.3 and hi[2] >= pts[:, 2].max() + 0.3
    assert hi[0] - lo[0] < np.ptp(pts[:, 0]) + 0.6 + 2 * 0.5     # no more than a cell beyond


def test_ground_grid_for_another_up_axis():
    up = np.array([0.0, 0.0, 1.0])
    verts, _ = sc.ground_grid(np.array([[0.0, 0.0, 3.0], [2.0, 1.0, 5.0]]), 1.5, 0.5, up=up)
    assert np.allclose(verts @ up, 1.5)


def test_planted_mask_and_contact_markers():
    # 4 frames, 3 graph vertices; foot joints 5 and 6 share vertex 2 (a zero-length bone),
    # foot joint 7 is vertex 1
    V = np.arange(4 * 3 * 3, dtype=float).reshape(4, 3, 3)
    joints = np.array([5, 6, 7])
    mask = np.array([[1, 0, 1], [1, 1, 0], [0, 1, 0], [0, 0, 1]], bool)
    run = types.SimpleNamespace(joint=6, held=np.array([11, 12, 99]))   # clip frames
    held = sc.planted_mask(joints, [run], 10, 13)
    assert held.tolist() == [[0, 0, 0], [0, 1, 0], [0, 1, 0], [0, 0, 0]]
    points, kept = sc.contact_markers(V, mask, np.array([2, 2, 1]), held)
    # one marker per (frame, vertex): (0,1) (0,2) (1,2) (2,2) (3,1)
    assert np.array_equal(points, V[[0, 0, 1, 2, 3], [1, 2, 2, 2, 1]])
    assert kept.tolist() == [False, False, True, True, False]
    # a control point keeps markers off itself
    near, k2 = sc.contact_markers(V, mask, np.array([2, 2, 1]), held, V[1, 2][None], 0.5)
    assert len(near) == 4 and not any(np.allclose(p, V[1, 2]) for p in near)
    assert k2.tolist() == [False, False, True, False]


def test_box_and_sphere_wireframes():
    lo, hi = np.array([1.0, 2.0, 3.0]), np.array([2.0, 4.0, 7.0])
    corners, edges = sc.box_lines(lo, hi)
    assert {tuple(c) for c in corners} == {(x, y, z) for x in (1, 2) for y in (2, 4)
                                           for z in (3, 7)}
    d = np.abs(corners[edges[:, 1]] - corners[edges[:, 0]])
    assert len(edges) == 12 and ((d > 0).sum(1) == 1).all()
    assert sorted(d.max(1).tolist()) == [1.0] * 4 + [2.0] * 4 + [4.0] * 4
    c = np.array([1.0, -2.0, 0.5])
    pts, lines = sc.sphere_lines(c, 2.0, meridians=4, parallels=3, segments=16)
    assert pts.shape == ((4 + 3) * 16, 3) and len(lines) == len(pts)
    assert np.allclose(np.linalg.norm(pts - c, axis=1), 2.0)
    # each circle is closed: every point starts one chord and ends one
    assert sorted(lines[:, 0]) == sorted(lines[:, 1]) == list(range(len(pts)))


def test_window_size_follows_the_renderer_unless_asked():
    assert sc.window_size(True) == sc.SOFTWARE_WINDOW == (560, 350)
    assert sc.window_size(False) == sc.GPU_WINDOW == (1280, 800)
    assert sc.window_size(True, 1280, 800) == (1280, 800)
    assert sc.window_size(True, 960) == (960, 600)             # the default's aspect
    assert sc.window_size(False, height=400) == (640, 400)
    assert parse_size("800x500", None, None) == (800, 500)
    assert parse_size(None, 1000, None) == (1000, None)
    for bad, message in (("800", "expected WIDTHxHEIGHT"), ("axb", "expected WIDTHxHEIGHT")):
        with pytest.raises(MotionlapError, match=message):
            parse_size(bad, None, None)
    with pytest.raises(MotionlapError, match="not both"):
        parse_size("800x500", 800, None)


@pytest.mark.parametrize("backend, gl, vk, expected", [
    ("opengl", "llvmpipe (LLVM 15.0.6, 256 bits)", [], ("llvmpipe (LLVM 15.0.6, 256 bits)", True)),
    ("opengl", "softpipe", [], ("softpipe", True)),
    ("opengl", "NVIDIA GeForce RTX 3060/PCIe/SSE2", [],
     ("NVIDIA GeForce RTX 3060/PCIe/SSE2", False)),
    ("opengl", None, [], (None, False)),
    ("vulkan", "llvmpipe", [("SwiftShader Device (Subzero)", 4)],
     ("SwiftShader Device (Subzero)", True)),
    ("vulkan", None, [("AMD Radeon RX 6800", 2), ("llvmpipe", 4)], ("AMD Radeon RX 6800", False)),
    ("vulkan", None, [("Some CPU device", 4)], ("Some CPU device", True)),
    ("vulkan", None, [], (None, False)),
])
def test_detect_renderer(monkeypatch, backend, gl, vk, expected):
    monkeypatch.setattr(o, "gl_renderer", lambda: gl)
    monkeypatch.setattr(o, "vulkan_devices", lambda: vk)
    assert o.detect_renderer(backend) == expected


def test_panel_lines():
    assert sc.renderer_text("llvmpipe (LLVM 15.0.6, 256 bits)", True, (560, 350), False) == \
        "software renderer (llvmpipe):\n560x350 for >= 30 frames/s"
    asked = sc.renderer_text("llvmpipe (LLVM 15.0.6, 256 bits)", True, (1280, 800), True)
    assert "1280x800 as asked" in asked and "560x350 plays at >= 30 frames/s" in asked
    assert sc.renderer_text("NVIDIA GeForce RTX 3060/PCIe/SSE2", False, (1280, 800), False) == \
        "renderer NVIDIA GeForce RTX 3060/PCIe/SSE2: 1280x800"
    kept = types.SimpleNamespace(converged=True, iterations=3, worst={"ground": 0.0})
    out = types.SimpleNamespace(contact_mode="keep", planted=[1, 2], ground=-0.5,
                                kept=kept)
    assert sc.kept_text(out) == \
        "contacts kept: 2 runs held\nground at -0.5, 3 iterations"
    out.contact_mode, out.ground = "off", None
    out.kept = types.SimpleNamespace(converged=False, iterations=12,
                                     worst={"ground": 0.01, "crate": 0.25})
    assert sc.kept_text(out) == "contacts off\nno ground\n12 iterations (max), crate off 0.25"
    out.kept.worst = {"ground": 0.0}
    assert sc.kept_text(out) == "contacts off\nno ground\n12 iterations (max)"
