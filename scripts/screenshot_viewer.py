"""Make the README's viewer screenshot: the real window, on a virtual screen.

    python scripts/screenshot_viewer.py [CLIP] [--out docs/viewer.png]

Starts Xvfb, opens ``motionlap view`` on the clip (default: the bundled walk)
focused on the right foot mid-clip, the first and last frames and the left
foot's contact pinned, drags the foot up with xdotool (from where the saved
view says ``--focus`` drew it) and saves a screenshot; exits 1 when the drag
saved no constraint on the foot. Needs xvfb, xdotool, imagemagick.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent

from motionlap.toolkit.io import load_motion  # noqa: E402
from motionlap.toolkit.paths import BUNDLED_CLIP  # noqa: E402
from motionlap.viewer.xdisplay import virtual_display  # noqa: E402


def start_edits(path: Path, num_frames: int, frame: int) -> None:
    """The session the screenshot starts from: both ends fixed, the left foot planted."""
    last = num_frames - 1
    path.write_text(json.dumps({"constraints": [
        {"frames": [0, 0], "fixed": True}, {"frames": [last, last], "fixed": True},
        {"joint": "LeftFoot", "frames": [frame - 25, frame + 25], "fixed": True}]}))


#: The window the screenshot is of (asked for: without a GPU the viewer opens smaller).
WIDTH, HEIGHT = 1280, 800


def window_size(x, wid: str) -> tuple[int, int]:
    geo = dict(line.split("=") for line in x("getwindowgeometry", "--shell", wid).splitlines()
               if "=" in line)
    return int(geo["WIDTH"]), int(geo["HEIGHT"])


def saved(x, wid: str, folder: Path, stem: str) -> tuple[dict, dict]:
    """Ctrl+S, and the EDITS.json and view (camera, layout, the --focus pixel) it wrote."""
    for name in (f"{stem}.edits.json", f"{stem}.view.json"):
        (folder / name).unlink(missing_ok=True)
    x("key", "--window", wid, "ctrl+s")
    for _ in range(240):
        if (folder / f"{stem}.view.json").exists():
            break
        time.sleep(0.25)
    time.sleep(0.8)
    return (json.loads((folder / f"{stem}.edits.json").read_text()),
            json.loads((folder / f"{stem}.view.json").read_text()))


def drag_and_shoot(x, wid: str, out: str, env: dict, folder: Path, stem: str) -> dict:
    """Drag the focused vertex (``--focus`` draws it at the centre of the 3D area: the view
    a save writes says where) up and right, then screenshot the screen; the saved edit."""
    x("windowmove", wid, 0, 0)
    time.sleep(3)
    _, view = saved(x, wid, folder, stem)
    cx, cy = (int(round(c)) for c in view["focus_pixel"])
    x("mousemove", "--window", wid, cx, cy)
    time.sleep(0.3)
    x("mousedown", 1)
    time.sleep(0.4)
    for i in range(1, 9):
        time.sleep(0.25)
        x("mousemove", "--window", wid, cx + 5 * i, cy - 10 * i)
    x("mouseup", 1)
    time.sleep(4)
    subprocess.run(["import", "-window", "root", out], env=env, check=True)
    edits, _ = saved(x, wid, folder, stem)
    return edits


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("clip", nargs="?", default=str(BUNDLED_CLIP))
    p.add_argument("--out", default=str(REPO / "docs" / "viewer.png"))
    p.add_argument("--frame", type=int, default=None)
    args = p.parse_args()
    m = load_motion(args.clip)
    frame = args.frame if args.frame is not None else m.num_frames // 2
    with virtual_display(160, f"{WIDTH + 100}x{HEIGHT + 100}x24") as display:
        env = {**os.environ, "DISPLAY": display}

        def x(*a):
            return subprocess.run(["xdotool", *map(str, a)], env=env, capture_output=True,
                                  text=True).stdout.strip()

        with tempfile.TemporaryDirectory() as tmp:
            edits = Path(tmp) / "start.json"
            start_edits(edits, m.num_frames, frame)
            view = subprocess.Popen([sys.executable, "-m", "motionlap.toolkit.cli", "view",
                                     args.clip, "--edits", str(edits),
                                     "--focus", f"RightFoot@{frame}", "--out", tmp,
                                     "--restore", "no", "--ghosts", "12",
                                     "--width", str(WIDTH), "--height", str(HEIGHT)],
                                    env=env, cwd=REPO,
                                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            wid = ""
            for _ in range(120):
                wid = x("search", "--name", "motionlap - ").split("\n")[0]
                if wid:
                    break
                time.sleep(0.25)
            edits = drag_and_shoot(x, wid, args.out, env, Path(tmp), Path(args.clip).stem)
            x("key", "--window", wid, "ctrl+q")
            view.wait(timeout=20)
    moved = [c for c in edits["constraints"] if "offset" in c and c.get("joint") == "RightFoot"]
    if not moved:
        print(f"{args.out}: the drag missed the foot (no offset constraint was saved)",
              file=sys.stderr)
        return 1
    print(f"wrote {args.out}: the drag moved RightFoot@{moved[0]['frame']} by "
          f"{[round(v, 3) for v in moved[0]['offset']]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
