"""The viewer for real: an Open3D window under Xvfb (Mesa lavapipe), driven by xdotool."""
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from viewer.xdisplay import virtual_display
from toolkit.bvh import read_bvh
from toolkit.cli import main

pytest.importorskip("open3d", reason="the viewer extra (open3d) is not installed")
NEEDED = ("Xvfb", "xdotool", "import")
MISSING = [t for t in NEEDED if shutil.which(t) is None]
needs_x = pytest.mark.skipif(bool(MISSING), reason=f"missing {MISSING}: apt-get install xvfb "
                             "xdotool imagemagick")
CLIP = "cmu_02_01_walk.bvh"
FOCUS_FRAME = 120
CHUNK = (60, 180)
W, H = 1280, 800


@pytest.fixture(scope="module")
def display():
    if MISSING:
        pytest.skip(f"missing {MISSING}")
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

    def __init__(self, display, clip, out, *extra):
        self.display = display
        env = {**os.environ, "DISPLAY": display}
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "toolkit.cli", "view", str(clip), "--out", str(out),
             "--width", str(W), "--height", str(H), *extra],
            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.wid = None
        end = time.time() + 90   # a loaded machine starts Open3D slowly: a bound, not a timing
        while time.time() < end:
            out_ = x(display, "search", "--name", "motionlap - ", check=False)
            if out_:
                self.wid = out_.splitlines()[0]
                break
            if self.proc.poll() is not None:
                break
            time.sleep(0.25)
        if not self.wid:
            if self.proc.poll() is None:
                self.proc.kill()
            pytest.fail(f"no viewer window: {self.proc.communicate()[0][-2000:]}")
        x(display, "windowmove", self.wid, 0, 0)
        time.sleep(2.5)  # first frames under lavapipe

    def origin(self):
        """Where the window's content is on the screen (screenshots are of the screen)."""
        geo = x(self.display, "getwindowgeometry", "--shell", self.wid)
        vals = dict(line.split("=") for line in geo.splitlines() if "=" in line)
        return int(vals["X"]), int(vals["Y"])

    def drag(self, dx, dy, steps=6, shot=None):
        cx, cy = W // 2, H // 2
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
    v.drag(60, 0, shot=tmp_path / "during.png")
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
    assert abs(xs.mean() - ox - (W // 2 + 60)) < 25 and abs(ys.mean() - oy - H // 2) < 25
    assert not ((pixels(before)[..., 2] < 60) & (pixels(before)[..., 0] > 220)).sum() > 30


@needs_x
def test_autosave_is_offered_back(display, cmu_clip, tmp_path):
    clip = cmu_clip(CLIP)
    args = ("--focus", f"RightFoot@{FOCUS_FRAME}", "--frames", f"{CHUNK[0]}:{CHUNK[1]}")
    v = Viewer(display, clip, tmp_path, *args, "--restore", "no")
    v.drag(0, -50)
    v.close()  # quit without saving: the autosave holds the drag
    stem = Path(CLIP).stem
    assert (tmp_path / f"{stem}.autosave.json").exists()
    assert not (tmp_path / f"{stem}.edits.json").exists()
    v = Viewer(display, clip, tmp_path, *args, "--restore", "yes")
    v.key("ctrl+s")
    v.close()
    edits = json.loads((tmp_path / f"{stem}.edits.json").read_text())
    (c,) = [c for c in edits["constraints"] if "offset" in c]
    assert c["joint"] == "RightFoot" and np.linalg.norm(c["offset"]) > 0.05


def test_no_display_is_a_clear_error(cmu_clip):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    r = subprocess.run([sys.executable, "-m", "toolkit.cli", "view", str(cmu_clip(CLIP))],
                       env=env, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert "xvfb" in r.stderr and "Traceback" not in r.stderr


def test_no_opengl_driver_is_a_clear_error_or_falls_back_to_vulkan(display, cmu_clip,
                                                                   monkeypatch):
    import open3d

    import viewer._open3d as o

    broken = {**os.environ, "DISPLAY": display, "LIBGL_DRIVERS_PATH": "/nonexistent",
              o.BACKEND_ENV: "opengl"}
    r = subprocess.run([sys.executable, "-m", "toolkit.cli", "view", str(cmu_clip(CLIP))],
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
    import viewer._open3d as o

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
    assert main(["render", str(clip), "--edits", str(edits), "-o", str(png)]) == 0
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
