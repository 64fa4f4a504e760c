"""``render --show/--camera/--compare/--ghosts 0``, videos as MP4, GIF and PNG folders, and a
followed character (pixels checked by colour: everything is drawn unlit, without
antialiasing)."""
import json

import numpy as np
import pytest

from helpers import require_extra, shared_path

require_extra("open3d", "viewer")

from motionlap.toolkit.bvh import read_bvh  # noqa: E402
from motionlap.toolkit.cli import main  # noqa: E402
from motionlap.viewer import scene as sc  # noqa: E402

EDIT = {"frames": [20, 140], "constraints": [
    {"frames": [20, 20], "fixed": True}, {"frames": [140, 140], "fixed": True},
    {"joint": "RightFoot", "frame": 80, "offset": [0.0, 3.0, 0.0]}]}


def pixels(path):
    from PIL import Image

    return np.asarray(Image.open(path).convert("RGB")).astype(int)


def colour(img, rgb, tol=6):
    return np.abs(img - 255 * np.asarray(rgb)).max(axis=2) < tol


def render(args, tmp_path, name="r.png"):
    out = tmp_path / name
    assert main(["render", *map(str, args), "-o", str(out), "--width", "320",
                 "--height", "200"]) == 0
    return out


@pytest.fixture(scope="module")
def edit_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("edit") / "lift.json"
    path.write_text(json.dumps(EDIT))
    return path


# the layers' own colours, and a layer each shows for sure on the bundled walk's edit
SIGNATURES = {"ghosts": [sc.EDITED_GHOST], "trajectories": [sc.TRAJECTORY],
              "ground": [sc.GROUND], "skeleton": [sc.EDITED], "original": [sc.ORIGINAL],
              "contacts": [sc.CONTACT, sc.KEPT]}


def drawn(img, layer):
    return sum(colour(img, rgb).sum() for rgb in SIGNATURES[layer])


@pytest.mark.parametrize("layer", sorted(SIGNATURES))
def test_a_layer_shows_alone_and_is_absent_when_not_asked(bundled_walk, edit_file, tmp_path,
                                                          layer):
    alone = pixels(render([bundled_walk, "--edits", edit_file, "--show", layer], tmp_path))
    others = [n for n in SIGNATURES if n != layer]
    rest = pixels(render([bundled_walk, "--edits", edit_file, "--show", ",".join(others)],
                         tmp_path, "rest.png"))
    assert drawn(alone, layer) > 20, layer
    assert drawn(rest, layer) == 0, layer
    for other in others:
        assert drawn(alone, other) == 0, (layer, other)


def test_no_ghosts_and_every_camera(bundled_walk, edit_file, tmp_path):
    none = pixels(render([bundled_walk, "--edits", edit_file, "--ghosts", "0"], tmp_path))
    some = pixels(render([bundled_walk, "--edits", edit_file, "--ghosts", "10"], tmp_path,
                         "g.png"))
    assert colour(none, sc.EDITED_GHOST).sum() == 0 < colour(some, sc.EDITED_GHOST).sum()
    for camera in sc.CAMERAS:
        img = pixels(render([bundled_walk, "--edits", edit_file, "--camera", camera],
                            tmp_path, f"{camera}.png"))
        assert colour(img, sc.EDITED).sum() > 20, camera


def test_compare_puts_the_original_left_and_the_edit_right(bundled_walk, edit_file, tmp_path):
    img = pixels(render([bundled_walk, "--edits", edit_file, "--compare"], tmp_path))
    left, right = img[:, :160], img[:, 160:]
    assert colour(left, sc.ORIGINAL).sum() > 20 and colour(left, sc.EDITED).sum() == 0
    assert colour(right, sc.EDITED).sum() > 20 and colour(right, sc.ORIGINAL).sum() == 0


def test_gif_and_a_folder_of_frames(bundled_walk, tmp_path):
    from PIL import Image

    m = read_bvh(bundled_walk)
    gif = render([bundled_walk, "--ghosts", "0"], tmp_path, "w.gif")
    with Image.open(gif) as im:
        assert im.n_frames == len(range(0, m.num_frames, max(round(1 / m.frame_time / 30), 1)))
    frames = tmp_path / "frames"
    assert main(["render", str(bundled_walk), "-o", f"{frames}/", "--width", "160",
                 "--height", "100"]) == 0
    pngs = sorted(frames.glob("frame_*.png"))
    assert len(pngs) == im.n_frames and pngs[0].name == "frame_00000.png"
    # a folder there already is not written into
    assert main(["render", str(bundled_walk), "-o", f"{frames}/"]) == 2


@pytest.mark.parametrize("args,word", [(["--show", "nope"], "--show"),
                                       (["--show", "character"], "--character"),
                                       (["--camera", "top"], "--camera"),
                                       (["--ghosts", "-1"], "ghosts")])
def test_bad_render_options_are_one_line(bundled_walk, tmp_path, capsys, args, word):
    out = tmp_path / "o.png"
    assert main(["render", str(bundled_walk), *args, "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and word in err[0], err
    assert not out.exists()


def test_a_followed_character_stays_in_view_for_the_clips_duration(characters_dir, cmu_clip,
                                                                   tmp_path):
    import imageio_ffmpeg

    avatar = shared_path(characters_dir / "valid_avatars" / "Black_M_1_Casual.glb")
    walk = tmp_path / "walk.glb"
    assert main(["retarget", str(cmu_clip("cmu_02_01_walk.bvh")), "--to", str(avatar),
                 "--scale", "0.056444", "-o", str(walk)]) == 0
    mp4 = tmp_path / "walk.mp4"
    assert main(["render", str(walk), "--character", str(walk), "--camera", "follow",
                 "--show", "character,ground", "-o", str(mp4), "--width", "640",
                 "--height", "360"]) == 0
    clip = read_bvh(cmu_clip("cmu_02_01_walk.bvh"))
    reader = imageio_ffmpeg.read_frames(str(mp4))
    meta = next(reader)
    frames = [np.frombuffer(f, np.uint8).reshape(360, 640, 3).astype(int) for f in reader]
    duration = len(frames) / meta["fps"]
    assert abs(duration - clip.num_frames * clip.frame_time) <= 2.0 / meta["fps"]
    for img in frames[::10]:
        # the character: darker than the white sky and every tone of the ground and its
        # grid (the video's compression blends those at their edges)
        body = img.max(axis=2) < 180
        ys, xs = np.nonzero(body)
        assert body.mean() > 0.03                      # a sensible part of the frame
        assert xs.min() > 5 and xs.max() < 634 and ys.min() > 5 and ys.max() < 354
