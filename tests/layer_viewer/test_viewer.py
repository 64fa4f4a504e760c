"""The viewer for real: an Open3D window under Xvfb (Mesa lavapipe), driven by xdotool."""
import gc
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from helpers import require_extra, require_tools

from motionlap.viewer.xdisplay import virtual_display
from motionlap.toolkit.bvh import read_bvh
from motionlap.toolkit.cli import main

require_extra("open3d", "viewer")
NEEDED = ("Xvfb", "xdotool", "import")
X_TOOLS = "apt-get install xvfb xdotool imagemagick (make venv does it as root)"


def needs_x(test):
    """The test runs on a virtual display: skipped without Xvfb, xdotool and ImageMagick's
    ``import``, failed so in CI."""
    import functools

    @functools.wraps(test)
    def run(*args, **kwargs):
        require_tools(*NEEDED, install=X_TOOLS)
        return test(*args, **kwargs)
    return run


CLIP = "cmu_02_01_walk.bvh"
FOCUS_FRAME = 120
CHUNK = (60, 180)
W, H = 1280, 800


@pytest.fixture(scope="module")
def display():
    require_tools(*NEEDED, install=X_TOOLS)
    with virtual_display(90, f"{W + 100}x{H + 100}x24") as d:
        yield d


def x(display, *args, check=True):
    return subprocess.run(["xdotool", *map(str, args)], env={**os.environ, "DISPLAY": display},
                          capture_output=True, text=True, check=check).stdout.strip()


def screenshot(display, path):
    subprocess.run(["import", "-window", "root", str(path)],
                   env={**os.environ, "DISPLAY": display}, check=True)
    return path


def settle(display, path, timeout=8.0):
    """Screenshot once the screen stops changing (software rendering can lag)."""
    end = time.time() + timeout
    screenshot(display, path)
    prev = path.read_bytes()
    while time.time() < end:
        time.sleep(0.4)
        screenshot(display, path)
        now = path.read_bytes()
        if now == prev:
            return path
        prev = now
    return path


def pixels(path):
    import open3d as o3d
    return np.asarray(o3d.io.read_image(str(path)))[..., :3].astype(int)


class Viewer:
    """`motionlap view` in a subprocess, on the virtual display."""

    def __init__(self, display, clip, out, *extra, size=(W, H)):
        self.display = display
        self.out, self.stem = Path(out), Path(str(clip).split("#")[0]).stem
        env = {**os.environ, "DISPLAY": display}
        flags = [] if size is None else ["--width", str(size[0]), "--height", str(size[1])]
        cmd = [sys.executable, "-m", "motionlap.toolkit.cli", "view", str(clip), "--out", str(out),
               *flags, *extra]
        for attempt in range(3):
            self.proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE,
                                         stderr=subprocess.STDOUT, text=True)
            self.wid = self._wait_for_window()
            if self.wid:
                break
            if self.proc.poll() is None:
                self.proc.kill()
            log = self.proc.communicate()[0]
            # Xvfb under load refuses a connection now and then while it answers the next
            # one: that is the test machine, not the viewer; anything else fails the test
            if "Failed to open display" not in log or attempt == 2:
                pytest.fail(f"no viewer window: {log[-2000:]}")
            time.sleep(1.0)
        x(display, "windowmove", self.wid, 0, 0)
        time.sleep(2.5)  # first frames under lavapipe

    def _wait_for_window(self):
        end = time.time() + 90   # a loaded machine starts Open3D slowly: a bound, not a timing
        while time.time() < end:
            found = x(self.display, "search", "--name", "motionlap - ", check=False)
            if found:
                return found.splitlines()[0]
            if self.proc.poll() is not None:
                return None
            time.sleep(0.25)
        return None

    def origin(self):
        """Where the window's content is on the screen (screenshots are of the screen)."""
        geo = x(self.display, "getwindowgeometry", "--shell", self.wid)
        vals = dict(line.split("=") for line in geo.splitlines() if "=" in line)
        return int(vals["X"]), int(vals["Y"])

    def focus_point(self):
        """Where ``--focus`` drew its vertex (window pixels): the centre of the 3D area, read
        from the view a save writes."""
        self.save(self.out, self.stem)
        view = json.loads((self.out / f"{self.stem}.view.json").read_text())
        return view["focus_pixel"]

    def drag(self, dx, dy, steps=6, shot=None, start=None):
        """Drag from ``start`` (window pixels; default: the --focus vertex) by (dx, dy)."""
        start = self.focus_point() if start is None else start
        cx, cy = int(round(start[0])), int(round(start[1]))
        x(self.display, "mousemove", "--window", self.wid, cx, cy)
        time.sleep(0.3)
        x(self.display, "mousedown", 1)
        time.sleep(0.4)
        for i in range(1, steps + 1):
            x(self.display, "mousemove", "--window", self.wid, cx + dx * i // steps,
              cy + dy * i // steps)
            time.sleep(0.25)
        if shot:
            settle(self.display, shot)
        x(self.display, "mouseup", 1)
        time.sleep(0.5)

    def size(self):
        geo = x(self.display, "getwindowgeometry", "--shell", self.wid)
        vals = dict(line.split("=") for line in geo.splitlines() if "=" in line)
        return int(vals["WIDTH"]), int(vals["HEIGHT"])

    def click(self, wx, wy):
        """A left click at window pixel (wx, wy): press and release a moment apart (the
        GUI sees a press and its release within one frame as no click)."""
        x(self.display, "mousemove", "--window", self.wid, wx, wy)
        time.sleep(0.3)
        x(self.display, "mousedown", 1)
        time.sleep(0.3)
        x(self.display, "mouseup", 1)
        time.sleep(1.5)

    def save(self, folder, stem):
        """Ctrl+S, and wait until the files are written (the save solves afresh)."""
        for f in folder.glob(f"{stem}.*.json"):
            if f.name.endswith((".edits.json", ".view.json")):
                f.unlink()
        x(self.display, "key", "--window", self.wid, "ctrl+s")
        end = time.time() + 60
        while time.time() < end and not (folder / f"{stem}.view.json").exists():
            time.sleep(0.2)
        time.sleep(0.8)     # the window redraws the saved solve
        return json.loads((folder / f"{stem}.edits.json").read_text())

    def key(self, *keys):
        x(self.display, "key", "--window", self.wid, *keys)
        time.sleep(1.2)

    def close(self):
        self.key("ctrl+q")
        try:
            return self.proc.communicate(timeout=20)[0]
        except subprocess.TimeoutExpired:
            self.proc.kill()
            return self.proc.communicate()[0]


@needs_x
def test_drag_a_foot_save_and_see_it(display, cmu_clip, tmp_path):
    clip = cmu_clip(CLIP)
    v = Viewer(display, clip, tmp_path, "--focus", f"RightFoot@{FOCUS_FRAME}",
               "--frames", f"{CHUNK[0]}:{CHUNK[1]}", "--restore", "no")
    before = settle(display, tmp_path / "before.png")
    fx, fy = v.focus_point()
    v.drag(60, 0, shot=tmp_path / "during.png", start=(fx, fy))
    ox, oy = v.origin()
    v.key("ctrl+s")
    log = v.close()
    stem = Path(CLIP).stem
    edits = json.loads((tmp_path / f"{stem}.edits.json").read_text())
    view = json.loads((tmp_path / f"{stem}.view.json").read_text())
    moving = [c for c in edits["constraints"] if "offset" in c]
    assert len(moving) == 1, (edits, log)
    c = moving[0]
    assert c["joint"] == "RightFoot" and c["frame"] == FOCUS_FRAME
    offset = np.array(c["offset"])
    right = np.array(view["camera_right"])
    assert np.linalg.norm(offset) > 0.05  # CMU units
    assert offset @ right > 0.9 * np.linalg.norm(offset)  # along the drag: screen right
    # the saved BVH replays the same edit and is unchanged outside the chunk
    m = read_bvh(clip)
    out = read_bvh(tmp_path / f"{stem}.edited.bvh")
    P0, P1 = m.positions(), out.positions()
    foot = m.skeleton.index("RightFoot")
    assert np.linalg.norm(P1[FOCUS_FRAME, foot] - P0[FOCUS_FRAME, foot]) > 0.05
    assert np.abs(P1[:CHUNK[0]] - P0[:CHUNK[0]]).max() < 1e-9
    assert np.abs(P1[CHUNK[1] + 1:] - P0[CHUNK[1] + 1:]).max() < 1e-9
    assert main(["edit", str(clip), "--edits", str(tmp_path / f"{stem}.edits.json"),
                 "-o", str(tmp_path / "replay.bvh"), "-q"]) == 0
    assert np.abs(read_bvh(tmp_path / "replay.bvh").positions() - P1).max() < 1e-6
    # the selected vertex is drawn highlighted (yellow) where the drag left it
    img = pixels(tmp_path / "during.png")
    yellow = (img[..., 0] > 220) & (img[..., 1] > 170) & (img[..., 1] < 230) & (img[..., 2] < 60)
    ys, xs = np.nonzero(yellow)
    assert len(xs) > 30, "no highlighted vertex on screen"
    assert abs(xs.mean() - ox - (fx + 60)) < 25 and abs(ys.mean() - oy - fy) < 25
    b = pixels(before)      # no vertex selected yet (the ground track is orange, not yellow)
    assert not ((b[..., 0] > 220) & (b[..., 1] > 170) & (b[..., 1] < 230) & (b[..., 2] < 60)
                ).sum() > 30


@needs_x
def test_a_drag_at_focus_lands_with_the_panel_open_and_folded(display, cmu_clip, tmp_path):
    clip = cmu_clip(CLIP)
    stem = Path(CLIP).stem
    v = Viewer(display, clip, tmp_path, "--focus", f"RightFoot@{FOCUS_FRAME}",
               "--frames", f"{CHUNK[0]}:{CHUNK[1]}", "--restore", "no")
    offsets = []
    for folded in (False, True):
        if folded:
            v.key("h")
        fx, fy = v.focus_point()
        view = json.loads((tmp_path / f"{stem}.view.json").read_text())
        x0, y0, w, h = view["scene_area"]
        assert view["panel_open"] is not folded
        assert (w >= view["window"][0] - 1) is folded     # folded: the whole window is 3D
        if not folded:      # --focus drew its vertex at the centre of the 3D area
            assert abs(fx - (x0 + w / 2)) <= 2 and abs(fy - (y0 + h / 2)) <= 2, (fx, fy, view)
        v.drag(40, -40, start=(fx, fy))
        edits = v.save(tmp_path, stem)
        (c,) = [c for c in edits["constraints"] if "offset" in c]
        assert c["joint"] == "RightFoot" and c["frame"] == FOCUS_FRAME
        offsets.append(np.array(c["offset"]))
    log = v.close()
    assert np.linalg.norm(offsets[0]) > 0.05, log
    assert np.linalg.norm(offsets[1] - offsets[0]) > 0.05, log    # the second drag landed too


@needs_x
def test_view_shows_only_the_layers_asked_from_the_camera_asked(display, cmu_clip, tmp_path):
    from motionlap.viewer import scene as sc

    clip = cmu_clip(CLIP)
    stem = Path(CLIP).stem
    shots = {}
    for name, extra in (("all", ()), ("some", ("--show", "skeleton,ground", "--camera",
                                               "front"))):
        v = Viewer(display, clip, tmp_path, "--restore", "no", *extra)
        v.save(tmp_path, stem)
        view = json.loads((tmp_path / f"{stem}.view.json").read_text())
        shots[name] = (window_pixels(display, tmp_path / f"{name}.png", v), view)
        v.close()

    def drawn(img, rgb):
        return (np.abs(img - 255 * np.asarray(rgb)).max(axis=2) < 8).sum()
    everything, some = shots["all"][0], shots["some"][0]
    for rgb in (sc.EDITED_GHOST, sc.TRAJECTORY, sc.PATH):
        assert drawn(everything, rgb) > 50 and drawn(some, rgb) == 0, rgb
    assert drawn(some, sc.EDITED) > 50 and drawn(some, sc.GROUND) > 50
    # from the front: the camera looks along the walk, not across it
    walk = read_bvh(clip).positions()[:, 0]
    heading = (walk[-1] - walk[0]) * [1, 0, 1]
    back = np.array(shots["some"][1]["view_matrix"])[2, :3]     # the camera's back axis
    side = np.array(shots["all"][1]["view_matrix"])[2, :3]
    unit = heading / np.linalg.norm(heading)
    assert abs(back @ unit) > 0.9 and abs(side @ unit) < 0.5


@needs_x
def test_the_screenshot_script_drags_the_foot_and_says_so(tmp_path):
    out = tmp_path / "viewer.png"
    done = subprocess.run([sys.executable, str(Path(__file__).resolve().parents[2] / "scripts" /
                                               "screenshot_viewer.py"), "--out", str(out)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "the drag moved RightFoot" in done.stdout and out.stat().st_size > 10_000


@needs_x
def test_drag_a_handle_of_the_ground_track_and_the_walk_follows(display, cmu_clip, tmp_path):
    clip = cmu_clip(CLIP)
    stem = Path(CLIP).stem
    v = Viewer(display, clip, tmp_path, "--restore", "no")
    v.save(tmp_path, stem)
    view = json.loads((tmp_path / f"{stem}.view.json").read_text())
    handles = np.array(view["path_handles"])
    k = len(handles) // 2
    settle(display, tmp_path / "before.png")
    v.drag(0, 70, start=handles[k], shot=tmp_path / "during.png")
    edits = v.save(tmp_path, stem)
    settle(display, tmp_path / "after.png")
    ox, oy = v.origin()
    log = v.close()
    assert "path" in edits and not edits["constraints"], (edits, log)
    m = read_bvh(clip)
    P0, P1 = m.positions(), read_bvh(tmp_path / f"{stem}.edited.bvh").positions()
    h = m.skeleton.height()
    # the handle's part of the walk moved, the ends stayed, and the feet are on the ground
    frame = int(round(k / (len(handles) - 1) * (m.num_frames - 1)))
    assert np.linalg.norm((P1[frame, 0] - P0[frame, 0])[[0, 2]]) > 0.05 * h, log
    assert np.linalg.norm((P1[0, 0] - P0[0, 0])[[0, 2]]) < 0.01 * h
    # towards the camera: the screen's down on the ground
    right = np.array(view["camera_right"])
    towards = np.cross(right, [0.0, 1.0, 0.0])     # -forward, on the ground
    assert (P1[frame, 0] - P0[frame, 0]) @ towards > 0.05 * h
    assert main(["edit", str(clip), "--edits", str(tmp_path / f"{stem}.edits.json"),
                 "-o", str(tmp_path / "replay.bvh"), "-q"]) == 0
    assert np.abs(read_bvh(tmp_path / "replay.bvh").positions() - P1).max() < 1e-4 * h
    # the track is drawn (dark orange) where the handle was dragged to
    img = pixels(tmp_path / "during.png")
    orange = (np.abs(img[..., 0] - 242) < 14) & (np.abs(img[..., 1] - 115) < 20) & \
        (img[..., 2] < 60)
    ys, xs = np.nonzero(orange)
    near = np.hypot(xs - ox - handles[k, 0], ys - oy - handles[k, 1] - 70) < 20
    assert near.sum() > 20, "the dragged handle is not drawn where the mouse is"


@needs_x
def test_autosave_is_offered_back(display, cmu_clip, tmp_path):
    clip = cmu_clip(CLIP)
    args = ("--focus", f"RightFoot@{FOCUS_FRAME}", "--frames", f"{CHUNK[0]}:{CHUNK[1]}")
    v = Viewer(display, clip, tmp_path, *args, "--restore", "no")
    v.drag(0, -50)
    v.key("k")  # the contacts off too
    v.close()  # quit without saving again: the autosave holds the drag
    stem = Path(CLIP).stem
    assert (tmp_path / f"{stem}.autosave.json").exists()
    saved = json.loads((tmp_path / f"{stem}.edits.json").read_text())   # before the drag
    assert not [c for c in saved["constraints"] if "offset" in c]
    v = Viewer(display, clip, tmp_path, *args, "--restore", "yes")
    edits = v.save(tmp_path, stem)
    v.close()
    (c,) = [c for c in edits["constraints"] if "offset" in c]
    assert c["joint"] == "RightFoot" and np.linalg.norm(c["offset"]) > 0.05
    assert edits["contacts"] == "off"


def window_pixels(display, path, v):
    """The window's part of a screenshot of the screen: (height, width, 3) int."""
    ox, oy = v.origin()
    w, h = v.size()
    return pixels(settle(display, path))[oy:oy + h, ox:ox + w]


@needs_x
def test_window_size_keep_contacts_toggle_and_the_world_on_screen(display, cmu_clip, tmp_path,
                                                                  monkeypatch):
    """No size given: the renderer's (560x350 on llvmpipe); a click on "keep contacts"
    re-solves without them (no held contact drawn), K brings them back; each is saved."""
    from motionlap.viewer import scene as sc
    from motionlap.viewer._open3d import detect_renderer

    clip = cmu_clip(CLIP)
    edits = tmp_path / "world.json"
    edits.write_text(json.dumps({
        "frames": list(CHUNK),
        "objects": [{"name": "crate", "box": {"min": [2.0, 0.0, -14.0], "max": [5.0, 4.0, -10.0]}}],
        "constraints": [{"frames": [CHUNK[0], CHUNK[0]], "fixed": True},
                        {"joint": "RightFoot", "frame": FOCUS_FRAME, "offset": [0.0, 3.0, 0.0]}]}))
    monkeypatch.setenv("DISPLAY", display)
    renderer, software = detect_renderer("opengl")
    v = Viewer(display, clip, tmp_path, "--edits", str(edits), "--restore", "no", size=None)
    assert v.size() == sc.window_size(software)
    stem = Path(CLIP).stem
    assert v.save(tmp_path, stem)["contacts"] == "keep"
    before = window_pixels(display, tmp_path / "keep.png", v)
    view = json.loads((tmp_path / f"{stem}.view.json").read_text())
    assert view["renderer"] == renderer and view["software_renderer"] is software
    assert view["window"] == list(sc.window_size(software))
    teal = (before[..., 0] < 40) & (before[..., 1] > 60) & \
        (np.abs(before[..., 2] - 1.09 * before[..., 1]) < 20)
    assert colour(before, sc.GROUND).sum() > 200 and teal.sum() > 30
    assert colour(before, sc.KEPT).sum() > 30
    bx, by, bw, bh = view["widgets"]["keep_contacts"]
    v.click(bx + 10, by + bh // 2)
    after = window_pixels(display, tmp_path / "off.png", v)
    assert colour(after, sc.KEPT).sum() == 0 and colour(after, sc.CONTACT).sum() > 30
    assert v.save(tmp_path, stem)["contacts"] == "off"
    v.key("k")
    saved = v.save(tmp_path, stem)
    log = v.close()
    assert saved["contacts"] == "keep", log


@needs_x
def test_virtual_display_never_runs_on_a_server_started_by_someone_else(display, monkeypatch):
    """Two test sessions picking the same free number at once: the loser moves on."""
    import motionlap.viewer.xdisplay as xd

    taken = int(display[1:])           # served by the module's Xvfb, as if it had just won
    real = xd.free_display
    monkeypatch.setattr(xd, "free_display", lambda first=150: taken if first <= taken
                        else real(first))
    with xd.virtual_display(taken) as mine:
        n = int(mine[1:])
        assert n != taken and xd.lock_owner(n) not in (None, xd.lock_owner(taken))
        assert xd.display_answers(mine)
    assert xd.display_answers(display)   # the other server is left alone


def test_no_display_is_a_clear_error(cmu_clip):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    r = subprocess.run([sys.executable, "-m", "motionlap.toolkit.cli", "view", str(cmu_clip(CLIP))],
                       env=env, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert "xvfb" in r.stderr and "Traceback" not in r.stderr


def test_no_opengl_driver_is_a_clear_error_or_falls_back_to_vulkan(display, cmu_clip,
                                                                   monkeypatch):
    import open3d

    import motionlap.viewer._open3d as o

    broken = {**os.environ, "DISPLAY": display, "LIBGL_DRIVERS_PATH": "/nonexistent",
              o.BACKEND_ENV: "opengl"}
    r = subprocess.run([sys.executable, "-m", "motionlap.toolkit.cli", "view", str(cmu_clip(CLIP))],
                       env=broken, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert "libgl1-mesa-dri" in r.stderr and "Traceback" not in r.stderr
    # not asked for by name: the window falls back to Open3D's Vulkan backend
    monkeypatch.setenv("DISPLAY", display)
    monkeypatch.setenv("LIBGL_DRIVERS_PATH", "/nonexistent")
    monkeypatch.delenv(o.BACKEND_ENV, raising=False)
    assert not o.glx_context_works()
    assert o.start_window_backend(open3d) == "vulkan"
    monkeypatch.delenv("LIBGL_DRIVERS_PATH")
    assert o.glx_context_works()


def test_no_vulkan_driver_is_a_clear_error(cmu_clip, tmp_path, monkeypatch, capsys):
    import motionlap.viewer._open3d as o

    monkeypatch.setattr(o, "VULKAN_ICD_DIRS", (str(tmp_path),))
    monkeypatch.delenv("VK_ICD_FILENAMES", raising=False)
    monkeypatch.delenv("VK_DRIVER_FILES", raising=False)
    out = tmp_path / "x.png"
    assert main(["render", str(cmu_clip(CLIP)), "-o", str(out)]) == 2
    assert "mesa-vulkan-drivers" in capsys.readouterr().err
    assert not out.exists()


def test_render_png_shows_both_motions_and_mp4_plays(cmu_clip, tmp_path):
    clip = cmu_clip(CLIP)
    edits = tmp_path / "e.json"
    edits.write_text(json.dumps({"frames": [1, 160], "constraints": [
        {"frames": [1, 1], "fixed": True},
        {"joint": "RightFoot", "frame": 80, "offset": [0, 4.0, 0]}]}))
    png = tmp_path / "r.png"
    # frame 70 drawn strong: near the edit, where the edited skeleton leaves the original
    # (with the paper's temporal weights an edit stays local: at frame 30 the two coincide);
    # at the middle (80) the foot's strong skeleton would cover the moving control point
    assert main(["render", str(clip), "--edits", str(edits), "-o", str(png),
                 "--frame", "70"]) == 0
    img = pixels(png)
    grey = (np.abs(img - 140).max(axis=2) < 25)                       # original, strong
    green = (img[..., 1] > 130) & (img[..., 0] < 80) & (img[..., 2] < 110)  # edited
    red = (img[..., 0] > 200) & (img[..., 1] < 60) & (img[..., 2] < 60)     # moving control
    blue = (img[..., 2] > 200) & (img[..., 0] < 60) & (img[..., 1] < 100)   # fixed controls
    assert grey.sum() > 200 and green.sum() > 200 and red.sum() > 20 and blue.sum() > 20
    mp4 = tmp_path / "r.mp4"
    assert main(["render", str(clip), "--edits", str(edits), "-o", str(mp4),
                 "--width", "320", "--height", "240"]) == 0
    import imageio_ffmpeg
    frames, _ = imageio_ffmpeg.count_frames_and_secs(str(mp4))
    assert frames == len(range(1, 161, 4))


WORLD_EDIT = {
    "frames": [20, 200],
    "objects": [{"name": "crate", "box": {"min": [2.0, 9.0, -16.0], "max": [5.5, 14.0, -11.0]}},
                {"name": "cup", "point": [14.0, 14.0, -5.0]}],
    "avoid": [{"object": "crate", "joints": ["RightHand"], "margin": 0.2}],
    "constraints": [{"frames": [20, 20], "fixed": True}, {"frames": [200, 200], "fixed": True},
                    {"joint": "RightHand", "frame": 100, "offset": [-3.0, -2.0, 0.0]}]}


def colour(img, rgb, tol=6):
    """Pixels of one colour (everything is drawn unlit and without antialiasing: exact)."""
    return np.abs(img - 255 * np.asarray(rgb)).max(axis=2) < tol


def drawn_at(picture, mask):
    """World points (n, 3) drawn on the pixels of ``mask``, from the depth buffer."""
    from motionlap.viewer import scene as sc

    depth = picture.drawer.depth()
    view, proj = picture.drawer.camera_matrices()
    h, w = depth.shape
    ys, xs = np.nonzero(mask & (depth < 1))
    return np.array([sc.unproject((x + 0.5, y + 0.5), 2 * depth[y, x] - 1, view, proj, w, h)
                     for y, x in zip(ys, xs)]).reshape(-1, 3)


def test_render_draws_the_ground_the_kept_contacts_and_the_objects(cmu_clip):
    """Every ground, object and held-contact pixel is where that thing is in the world."""
    from motionlap.viewer import scene as sc
    from motionlap.viewer.render import ChunkPicture

    motion = read_bvh(cmu_clip(CLIP))
    height = motion.skeleton.height()
    pic = ChunkPicture(motion, WORLD_EDIT, 960, 540, 15)
    pic.show_frame(110)
    img = pic.drawer.image()[..., :3].astype(int)
    solved = pic.solved
    # the ground grid, at the height the edit keeps (the clip's floor by default)
    ground = drawn_at(pic, colour(img, sc.GROUND))
    assert len(ground) > 1000 and solved.ground == pytest.approx(motion.positions()[..., 1].min())
    assert np.mean(np.abs(ground[:, 1] - solved.ground) < 0.005 * height) > 0.95
    # the objects (teal, the point's sphere shaded): on the box's edges or at the cup
    teal = (img[..., 0] < 40) & (img[..., 1] > 60) & (np.abs(img[..., 2] - 1.09 * img[..., 1]) < 20)
    at = drawn_at(pic, teal)
    box, cup = solved.objects["crate"], solved.objects["cup"]
    to_box = np.linalg.norm(at - np.clip(at, box.low, box.high), axis=1)
    to_cup = np.linalg.norm(at - cup.point, axis=1)
    on_box, on_cup = to_box < 0.01 * height, to_cup < 0.03 * height   # the cup's sphere: 0.015
    assert on_box.sum() > 200 and on_cup.sum() > 20
    assert np.mean(on_box | on_cup) > 0.95
    # held contact frames (magenta) on the feet's edited paths, where the edit holds them
    held = np.concatenate([solved.edited[r.held, r.joint] for r in solved.planted])
    kept = drawn_at(pic, colour(img, sc.KEPT))
    assert len(kept) > 50
    assert np.mean(np.linalg.norm(kept[:, None] - held[None], axis=2).min(1) < 0.02 * height) > 0.9
    # no ground, no contacts kept: neither is drawn; the contact frames still are (orange).
    # (Filament aborts when two offscreen renderers live at once: the first goes first)
    del pic
    gc.collect()
    bare = ChunkPicture(motion, dict(WORLD_EDIT, ground=False, contacts="off"), 960, 540, 15)
    bare.show_frame(110)
    img = bare.drawer.image()[..., :3].astype(int)
    assert colour(img, sc.GROUND).sum() == 0 and colour(img, sc.KEPT).sum() == 0
    assert colour(img, sc.CONTACT).sum() > 50
