"""What the viewer draws (plain arrays, no window): simplified paths, culled lines, frame counts."""
import numpy as np
import pytest

from motionlap.toolkit.bvh import read_bvh
from motionlap.toolkit.errors import MotionlapError
from motionlap.viewer import scene as sc
from motionlap.viewer._open3d import BACKEND_ENV, window_backend
from motionlap.viewer.window_bench import presented_rows


def chord_errors(paths, keep):
    """Largest distance of each original sample to the chord drawn over it."""
    F, P = keep.shape
    worst = 0.0
    for p in range(P):
        kept = np.flatnonzero(keep[:, p])
        for a, b in zip(kept[:-1], kept[1:]):
            x, c = paths[a:b + 1, p] - paths[a, p], paths[b, p] - paths[a, p]
            t = np.clip(x @ c / max(c @ c, 1e-300), 0, 1)
            worst = max(worst, np.linalg.norm(x - t[:, None] * c, axis=1).max())
    return worst


@pytest.fixture(scope="module")
def walk_paths(cmu_clip):
    motion = read_bvh(cmu_clip("cmu_131_02_start_walk_stop.bvh")).slice(0, 1000)
    return motion.positions(), motion.skeleton.height()


def test_simplified_paths_stay_within_tolerance_and_drop_most_samples(walk_paths):
    paths, height = walk_paths
    tol = 1e-3 * height
    keep = sc.simplify_paths(paths, tol)
    assert keep.shape == paths.shape[:2]
    assert keep[0].all() and keep[-1].all()
    assert chord_errors(paths, keep) <= tol * (1 + 1e-5)
    assert keep.mean() < 0.4                     # measured 0.21 on this clip
    # a tighter tolerance keeps more samples, never fewer
    assert sc.simplify_paths(paths, tol / 4).sum() > keep.sum()


def test_chord_deviation_agrees_with_the_drawn_chords(walk_paths):
    paths, height = walk_paths
    keep = sc.simplify_paths(paths, 3e-3 * height)
    keep[::7] = True
    dev = sc.chord_deviation(paths, keep)
    assert dev.shape == (paths.shape[1],)
    assert np.isclose(dev.max(), chord_errors(paths, keep), rtol=1e-6)
    p = int(np.argmax(dev))
    assert np.isclose(dev[p], chord_errors(paths[:, p:p + 1], keep[:, p:p + 1]), rtol=1e-6)


def test_a_drag_keeps_its_samples_within_the_slack_and_the_release_is_exact(walk_paths):
    paths, height = walk_paths
    tol = 1e-3 * height
    drag = sc.PathSimplifier(tol, slack=3.0)
    first = drag(paths).copy()
    assert np.array_equal(first, sc.simplify_paths(paths, tol))
    bump = np.exp(-0.5 * ((np.arange(len(paths)) - 500) / 40.0) ** 2)[:, None, None]
    moved = paths.copy()
    moved[:, :3] += bump * np.array([0.0, 0.02, 0.01]) * height   # three paths bent
    keep = drag(moved)
    assert chord_errors(moved, keep) <= 3.0 * tol * (1 + 1e-5)
    # the paths that did not move keep their samples
    assert np.array_equal(keep[:, 3:], first[:, 3:])
    drag.forget()
    assert np.array_equal(drag(moved), sc.simplify_paths(moved, tol))


def test_the_bounding_box_is_the_points_extent():
    pts = np.random.default_rng(1).normal(size=(50, 7, 3))
    lo, hi = sc.bounding_box(pts)
    assert np.array_equal(lo, pts.reshape(-1, 3).min(0))
    assert np.array_equal(hi, pts.reshape(-1, 3).max(0))


def test_simplify_keeps_corners_and_drops_straight_runs():
    t = np.linspace(0, 1, 65)
    straight = np.stack([t, 2 * t, 0 * t], axis=1)
    spike = straight.copy()
    spike[40, 2] = 0.5
    keep = sc.simplify_paths(np.stack([straight, spike], axis=1), 1e-6)
    assert np.flatnonzero(keep[:, 0]).tolist() == [0, 64]
    assert keep[40, 1] and keep[:, 1].sum() < 12


def test_trajectory_lines_join_kept_samples_and_cull_undrawn_spans():
    F, Jg = 9, 2
    pos = np.random.default_rng(0).normal(size=(F, Jg, 3))
    keep = np.zeros((F, Jg), bool)
    keep[[0, 4, 8], 0] = True
    keep[:, 1] = True
    _, lines = sc.trajectory_lines(pos, keep)
    frames, verts = np.divmod(lines, Jg)
    assert (verts[:, 0] == verts[:, 1]).all()
    assert sorted(map(tuple, frames[verts[:, 0] == 0])) == [(0, 4), (4, 8)]
    assert len(lines) == 2 + (F - 1)
    draw = np.zeros((F, Jg), bool)
    draw[6, 0] = True                             # inside the kept span 4-8 of vertex 0
    _, culled = sc.trajectory_lines(pos, keep, draw)
    assert np.divmod(culled, Jg)[0].tolist() == [[4, 8]]


def test_skeleton_lines_cull_bones_with_no_drawn_end():
    bones = np.array([[0, 1], [1, 2]])
    pos = np.zeros((2, 3, 3))
    draw = np.zeros((2, 3), bool)
    draw[1, 2] = True
    _, lines = sc.skeleton_lines(pos, bones, draw)
    assert lines.tolist() == [[4, 5]]             # frame 1, bone 1-2
    assert len(sc.skeleton_lines(pos, bones)[1]) == 4


def test_presented_rows_read_mesa_counts(tmp_path, monkeypatch):
    for var in ("GALLIUM_HUD_DUMP_DIR", "VK_INSTANCE_LAYERS", "VK_LAYER_MESA_OVERLAY_CONFIG"):
        monkeypatch.delenv(var, raising=False)
    assert presented_rows() is None
    monkeypatch.setenv("GALLIUM_HUD_DUMP_DIR", str(tmp_path))
    assert presented_rows() == []
    (tmp_path / "fps").write_text("fps\n14.5\n16.25\n")
    assert presented_rows() == [14.5, 16.25]
    monkeypatch.delenv("GALLIUM_HUD_DUMP_DIR")
    csv = tmp_path / "overlay.csv"
    csv.write_text("device, format, fps\n0, 0, 7.60\n0, 0, 8.10\n")
    monkeypatch.setenv("VK_INSTANCE_LAYERS", "VK_LAYER_MESA_overlay")
    monkeypatch.setenv("VK_LAYER_MESA_OVERLAY_CONFIG", f"no_display,fps,output_file={csv}")
    assert presented_rows() == [7.6, 8.1]


def test_window_backend_from_the_environment(monkeypatch):
    monkeypatch.delenv(BACKEND_ENV, raising=False)
    assert window_backend() == "opengl"
    monkeypatch.setenv(BACKEND_ENV, "Vulkan")
    assert window_backend() == "vulkan"
    monkeypatch.setenv(BACKEND_ENV, "metal")
    with pytest.raises(MotionlapError, match="expected 'opengl' or 'vulkan'"):
        window_backend()


def test_headlight_lights_what_faces_the_camera():
    # a camera turned 90 degrees about y: its back axis is world +x
    view = np.eye(4)
    view[:3, :3] = [[0, 0, -1], [0, 1, 0], [1, 0, 0]]
    normals = np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 0, 1.0]])
    c = sc.headlight_colors(normals, view, color=np.ones(3), ambient=0.3)
    assert c[0, 0] > 0.9                          # towards the camera (light a little above)
    assert np.allclose(c[1], 0.3) and np.allclose(c[2], 0.3)   # away, sideways: ambient only
    assert c.min() >= 0 and c.max() <= 1
