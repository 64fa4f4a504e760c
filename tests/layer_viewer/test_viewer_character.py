"""``motionlap view CLIP --character CHARACTER.glb``: a rigged glTF character, textured,
deformed live from the edit.

:class:`motionlap.skinning.rig_live.LiveRig` against the rig's own skinning
(:meth:`motionlap.skinning.rig.Rig.deform`) and against a glTF animation sampled here
from the file's nodes; then the real window under Xvfb (the fixtures and
helpers of ``test_viewer.py``): the character's texture on screen where its
mesh projects, following the frame, a drag and the saved edit; ``M`` hides it.
"""
import json
import time

import numpy as np
import pytest

from helpers import not_installed, require_tools, shared_path

from motionlap.skinning.gltf_doc import quat_xyzw_to_matrix
from motionlap.skinning.rig import load_rig
from motionlap.skinning.rig_live import LiveRig
from motionlap.toolkit.cli import main
from motionlap.toolkit.errors import MotionlapError
from motionlap.toolkit.io import load_motion

MANNY = ("kaykit_manny", "manny_med_mod.gltf")
MANNY_ANIMS = ("kaykit_manny", "Med_General_anim.glb")
CESIUM = ("cesium_man", "CesiumMan.glb")
THROW = "Rig_Medium|Throw"     # 43 frames, the right hand travels 0.85 (Manny is 2.2 tall)


def character(characters_dir, where):
    return shared_path(characters_dir.joinpath(*where))


def channel_value(doc, sampler, t: float, path: str) -> np.ndarray:
    """One channel of an animation at time ``t``: its key's value there, else between the
    keys around ``t`` (linear; spherical for rotations; the value itself for STEP)."""
    times = np.asarray(doc.accessor(sampler["input"]), dtype=np.float64).reshape(-1)
    values = np.asarray(doc.accessor(sampler["output"]), dtype=np.float64)
    values = values.reshape(len(times) * (3 if sampler.get("interpolation") == "CUBICSPLINE"
                                          else 1), -1)
    if sampler.get("interpolation") == "CUBICSPLINE":
        values = values[1::3]                   # in-tangent, value, out-tangent
    k = int(np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 1))
    if t <= times[0] or k == len(times) - 1 or abs(times[k] - t) < 1e-9 \
            or sampler.get("interpolation") == "STEP":
        return values[k]       # before the first key and after the last: held (the spec)
    a = (t - times[k]) / (times[k + 1] - times[k])
    v0, v1 = values[k], values[k + 1]
    if path != "rotation":
        return v0 + a * (v1 - v0)
    if v0 @ v1 < 0:
        v1 = -v1
    angle = np.arccos(np.clip(v0 @ v1, -1.0, 1.0))
    if angle < 1e-9:
        return v0
    return (np.sin((1 - a) * angle) * v0 + np.sin(a * angle) * v1) / np.sin(angle)


def sampled_world(rig, doc, animation: int, t: float) -> np.ndarray:
    """World transforms (J, 4, 4) of the rig's joints at time ``t`` of an animation, from the
    file's nodes with the animated values put in."""
    local = {i: doc.local_matrix(i).copy() for i in range(len(doc.nodes))}
    trs = {}
    anim = doc.json["animations"][animation]
    for ch in anim["channels"]:
        node, path = ch["target"]["node"], ch["target"]["path"]
        if path in ("translation", "rotation", "scale"):
            trs.setdefault(node, {})[path] = channel_value(doc, anim["samplers"][ch["sampler"]],
                                                           t, path)
    for node, props in trs.items():
        n = doc.nodes[node]
        T = props.get("translation", n.get("translation", (0, 0, 0)))
        R = quat_xyzw_to_matrix(np.asarray(props.get("rotation", n.get("rotation", (0, 0, 0, 1))),
                                           dtype=np.float64))
        S = props.get("scale", n.get("scale", (1, 1, 1)))
        M = np.eye(4)
        M[:3, :3] = R * np.asarray(S, dtype=np.float64)[None, :]
        M[:3, 3] = T
        local[node] = M
    world = {}

    def get(i):
        if i not in world:
            p = int(doc.parents[i])
            world[i] = local[i] if p < 0 else get(p) @ local[i]
        return world[i]

    return np.stack([get(int(n)) for n in rig.nodes])


def max_vertex_error(a, b) -> float:
    return max(float(np.abs(np.asarray(x, float) - np.asarray(y, float)).max())
               for x, y in zip(a, b))


# ----------------------------------------------------------------- LiveRig
@pytest.mark.parametrize("where, clip", [(CESIUM, CESIUM + ("animation3",)),
                                         (MANNY, MANNY_ANIMS + ("Rig_Medium|Idle_A",))])
def test_at_rest_the_live_rig_gives_the_rigs_rest_pose(characters_dir, where, clip):
    path = character(characters_dir, where)
    motion = load_motion(f"{character(characters_dir, clip[:2])}#{clip[2]}")
    live = LiveRig(path, motion.skeleton, motion, quiet=True)
    rig = load_rig(path, require_legs=False, humanoid=False)
    expected = rig.deform(rig.rest_world)
    got = live.deform(motion.skeleton.rest_positions())    # positions alone: fitted from rest
    assert len(got) == len(expected) == len(rig.primitives)
    assert max_vertex_error(got, expected) < 1e-5 * live.rig.height()


@pytest.mark.parametrize("where, anims, animation", [(CESIUM, CESIUM, 3),
                                                     (MANNY, MANNY_ANIMS, THROW)])
def test_a_frame_of_a_gltf_animation_is_the_rig_skinned_by_that_animations_pose(
        characters_dir, where, anims, animation):
    """The clip read from the file, posed by LiveRig from its joint positions (and its own
    rotations as the prediction), against the file's nodes animated to that key here."""
    from motionlap.skinning.gltf_doc import GltfDocument

    path = character(characters_dir, where)
    source = character(characters_dir, anims)
    doc = GltfDocument(source)
    names = [a.get("name") or f"animation{i}" for i, a in enumerate(doc.json["animations"])]
    index = animation if isinstance(animation, int) else names.index(animation)
    motion = load_motion(f"{source}#{names[index]}")
    live = LiveRig(path, motion.skeleton, motion, quiet=True)
    rig = load_rig(path, require_legs=False, humanoid=False)
    anim_rig = load_rig(source, require_legs=False, humanoid=False)
    P = motion.positions()
    for f in (0, motion.num_frames // 3, motion.num_frames // 2, motion.num_frames - 1):
        W = sampled_world(anim_rig, doc, index, f * motion.frame_time)
        # the character's joints in the animation file's order (a file of clips may carry more)
        W = W[[anim_rig.names.index(n) for n in rig.names]]
        expected = rig.deform(W)
        assert max_vertex_error(live.deform(P[f], frame=f), expected) < 1e-4 * live.rig.height()


def test_positions_alone_put_every_joint_there_and_its_bones_along_the_clips(characters_dir):
    """Without the source rotations each joint is turned so its rest bones point where the
    clip's do (the fit of motionlap.toolkit.fitting), and sits at the clip's position."""
    path = character(characters_dir, CESIUM)
    motion = load_motion(f"{path}#animation3")
    live = LiveRig(path, motion.skeleton, quiet=True)
    sk = motion.skeleton
    P = motion.positions()[7]
    W = live.world_transforms(P)
    rest = live.rig.rest_world
    order = [live.rig.names.index(n) for n in sk.names]
    assert np.allclose(W[order, :3, 3], P, atol=1e-9)
    for j, kids in enumerate(sk.child_lists()):
        if len(kids) != 1:
            continue
        k = kids[0]
        a, b = order[j], order[k]
        bone_rest = rest[b, :3, 3] - rest[a, :3, 3]
        carried = W[a, :3, :3] @ np.linalg.solve(rest[a, :3, :3], bone_rest)
        now = P[k] - P[j]
        assert np.allclose(carried / np.linalg.norm(carried), now / np.linalg.norm(now),
                           atol=1e-6)


def test_a_clip_of_the_character_with_its_prop_slots_attaches(characters_dir):
    """KayKit's animation file has two joints the character lacks (handslot.l/r): left out."""
    motion = load_motion(f"{character(characters_dir, MANNY_ANIMS)}#{THROW}")
    live = LiveRig(character(characters_dir, MANNY), motion.skeleton, motion, quiet=True)
    assert sorted(live.ignored) == ["handslot.l", "handslot.r"]


def test_a_clip_not_on_the_character_is_one_line_and_exit_2(characters_dir, cmu_clip,
                                                            tmp_path, capsys):
    manny = character(characters_dir, MANNY)
    clip = cmu_clip("cmu_02_01_walk.bvh")
    with pytest.raises(MotionlapError, match="not the character's"):
        LiveRig(manny, load_motion(clip).skeleton)
    assert main(["view", str(clip), "--character", str(manny), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "retarget" in err[0] and "Traceback" not in err[0]
    with pytest.raises(SystemExit) as e:    # argparse: --mesh and --character together
        main(["view", str(clip), "--character", str(manny), "--mesh", "m.obj"])
    assert e.value.code == 2


def test_parts_carry_the_textures_and_uv_of_every_primitive(characters_dir):
    """PNG beside a .gltf (KayKit), JPEG in a GLB (CesiumMan), WebP in a GLB (VALID)."""
    for where, anim in ((MANNY, MANNY_ANIMS + ("Rig_Medium|Idle_A",)),
                        (CESIUM, CESIUM + ("animation0",)),
                        (("valid_avatars", "AIAN_F_1_Casual.glb"), None)):
        path = character(characters_dir, where)
        if anim is None:     # no animation: the character's rest pose as a one-frame clip
            from motionlap.skinning.gltf_motion import _motion_from_world

            rig = load_rig(path, require_legs=False, humanoid=False)
            skeleton = _motion_from_world(rig, rig.rest_world[None], 1 / 30).skeleton
        else:
            skeleton = load_motion(f"{character(characters_dir, anim[:2])}#{anim[2]}").skeleton
        live = LiveRig(path, skeleton, quiet=True)
        parts = live.parts()
        assert len(parts) == len(live.rig.primitives)
        for part, prim in zip(parts, live.rig.primitives):
            assert part.image is not None, (where, part.material)
            assert part.image.dtype == np.uint8 and part.image.shape[2] in (3, 4)
            assert part.image[..., :3].std() > 10                      # a picture, not a fill
            assert part.uv.shape == (len(prim.positions), 2)
            assert np.array_equal(part.triangles, prim.triangles)


def test_a_texture_that_cannot_be_decoded_falls_back_to_the_base_colour_once(
        characters_dir, monkeypatch, capsys):
    path = character(characters_dir, MANNY)
    motion = load_motion(f"{character(characters_dir, MANNY_ANIMS)}#Rig_Medium|Idle_A")
    live = LiveRig(path, motion.skeleton, quiet=True)
    live.quiet = False
    monkeypatch.setattr(live.rig.doc, "image_bytes", lambda i: (b"not a picture", "image/png"))
    parts = live.parts()
    assert all(p.image is None and p.uv is None for p in parts)
    assert all(np.allclose(p.color, 1.0) for p in parts)
    err = capsys.readouterr().err
    assert err.count("is not shown") == 1 and "base colour" in err


def test_without_pillow_png_and_jpeg_textures_are_read_by_open3d(characters_dir, monkeypatch):
    """The viewer's decoder of last resort (:func:`motionlap.viewer.drawing.decode_image`)."""
    from motionlap.viewer.drawing import decode_image

    not_installed(monkeypatch, "PIL")                  # import PIL (and PIL.Image) fails
    for where, clip in ((MANNY, f"{character(characters_dir, MANNY_ANIMS)}#Rig_Medium|Idle_A"),
                        (CESIUM, f"{character(characters_dir, CESIUM)}#animation0")):
        live = LiveRig(character(characters_dir, where), load_motion(clip).skeleton,
                       decode=decode_image)
        image = live.parts()[0].image
        assert image is not None and image.ndim == 3 and image[..., :3].std() > 10


def test_view_hands_the_character_to_the_window(characters_dir, tmp_path, monkeypatch):
    import motionlap.viewer.app

    made = []

    class FakeWindow:
        def __init__(self, session, **options):
            made.append(options)

        def run(self):
            pass

    monkeypatch.setattr(motionlap.viewer.app, "EditorWindow", FakeWindow)
    clip = f"{character(characters_dir, MANNY_ANIMS)}#{THROW}"
    assert main(["view", clip, "--character", str(character(characters_dir, MANNY)),
                 "--out", str(tmp_path), "--restore", "no"]) == 0
    (options,) = made
    assert isinstance(options["character"], LiveRig) and options["mesh"] is None


def test_render_draws_the_character_textured(characters_dir, tmp_path):
    """``motionlap render --character``: offscreen, the same drawing as the window."""
    import gc

    import open3d as o3d

    gc.collect()      # Filament aborts when two offscreen renderers live at once
    png = tmp_path / "manny.png"
    clip = f"{character(characters_dir, MANNY_ANIMS)}#{THROW}"
    assert main(["render", clip, "--character", str(character(characters_dir, MANNY)),
                 "-o", str(png), "--frame", "20", "--width", "480", "--height", "270"]) == 0
    img = np.asarray(o3d.io.read_image(str(png)))[..., :3].astype(int)
    red, blue = texture_colours(img)
    assert red.sum() > 1500 and blue.sum() > 300


# ------------------------------------------------------------- the window
from test_viewer import NEEDED, X_TOOLS, W, H, Viewer, needs_x, window_pixels  # noqa: E402


@pytest.fixture
def display():
    """A virtual screen of the window test's own (as test_viewer.py's), answering before the
    window opens: a server that did not come up in the full suite once made the window fail
    with "Failed to open display"."""
    from motionlap.viewer.xdisplay import display_answers, virtual_display

    require_tools(*NEEDED, install=X_TOOLS)
    # not test_viewer.py's number: its server may still be going away when this one starts
    with virtual_display(120, f"{W + 100}x{H + 100}x24") as d:
        end = time.time() + 60          # a bound on a loaded machine, not a timing
        while not display_answers(d) and time.time() < end:
            time.sleep(0.2)
        assert display_answers(d), f"the virtual display {d} does not answer"
        yield d


def texture_colours(img):
    """Manny's two halves: strong red and strong blue (nothing else on screen is either: the
    trajectories are a light blue, the panel grey)."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    red = (r > 110) & (g < 60) & (b < 60)
    blue = (b > 100) & (r < 50) & (g < 110) & (b > g + 40)
    return red, blue


def projected_mask(live, positions, frame, view, shape, radius=2, samples=12):
    """Window pixels (h, w) the character's triangles cover, projected with the saved camera,
    grown by ``radius`` pixels: each triangle is sampled on a barycentric grid
    (``samples`` per edge; Manny's triangles are under 40 pixels across here)."""
    from motionlap.viewer import scene as sc

    verts = live.deform(positions, frame=frame)
    k = np.arange(samples + 1)
    a, b = np.meshgrid(k, k, indexing="ij")
    keep = a + b <= samples
    bary = np.stack([a[keep], b[keep], samples - a[keep] - b[keep]], axis=1) / samples
    points = np.concatenate([np.einsum("sc,tcd->tsd", bary, v[p.triangles]).reshape(-1, 3)
                             for v, p in zip(verts, live.parts())])
    x0, y0, w, h = view["viewport"]
    px, z = sc.project(points, np.array(view["view_matrix"]),
                       np.array(view["projection_matrix"]), w, h)
    ok = np.isfinite(z) & (np.abs(z) <= 1)
    mask = np.zeros(shape, bool)
    xs = np.clip((px[ok, 0] + x0).astype(int), 0, shape[1] - 1)
    ys = np.clip((px[ok, 1] + y0).astype(int), 0, shape[0] - 1)
    mask[ys, xs] = True
    grown = mask.copy()
    for dy in range(-radius, radius + 1):
        for dx in range(-radius, radius + 1):
            grown |= np.roll(np.roll(mask, dy, 0), dx, 1)
    return grown


@needs_x
def test_the_character_is_drawn_textured_where_it_is_and_moves_with_frames_and_drags(
        display, characters_dir, tmp_path):
    manny = character(characters_dir, MANNY)
    clip = f"{character(characters_dir, MANNY_ANIMS)}#{THROW}"
    motion = load_motion(clip)
    live = LiveRig(manny, motion.skeleton, motion, quiet=True)
    P = motion.positions()
    frame = 10
    v = Viewer(display, clip, tmp_path, "--character", str(manny), "--frames", "0:42",
               "--focus", f"hand.r@{frame}", "--restore", "no")
    stem = "Med_General_anim"
    v.save(tmp_path, stem)            # the camera, to know where the character must be
    view = json.loads((tmp_path / f"{stem}.view.json").read_text())
    before = window_pixels(display, tmp_path / "character.png", v)
    assert before.shape[:2] == (H, W)
    where = projected_mask(live, P[frame], frame, view, before.shape[:2])
    red, blue = texture_colours(before)
    # textured: both halves of the texture on screen, about all of it on the character
    assert (red & where).sum() > 3000 and (blue & where).sum() > 3000
    assert ((red | blue) & ~where).sum() < 0.02 * ((red | blue) & where).sum()
    # ...and shaded: the red half is not one flat colour
    assert before[red & where][:, 0].std() > 8
    # another frame: the character's pixels move to where its mesh now projects
    v.key("shift+Right")
    v.key("shift+Right")
    later = window_pixels(display, tmp_path / "character_frame30.png", v)
    moved = np.abs(later - before).max(axis=2) > 40
    assert (moved & (where | projected_mask(live, P[30], 30, view, later.shape[:2]))).sum() > 2000
    red2, blue2 = texture_colours(later)
    there = projected_mask(live, P[30], 30, view, later.shape[:2])
    assert ((red2 | blue2) & ~there).sum() < 0.02 * ((red2 | blue2) & there).sum()
    # back to the focus frame and drag the right hand up: the arm follows it, live
    v.key("shift+Left")
    v.key("shift+Left")
    back = window_pixels(display, tmp_path / "character_back.png", v)
    v.drag(0, -90)
    dragged = window_pixels(display, tmp_path / "character_dragged.png", v)
    assert (np.abs(dragged - back).max(axis=2) > 40).sum() > 1500
    edits = v.save(tmp_path, stem)    # solved afresh, drawn again
    saved = window_pixels(display, tmp_path / "character_saved.png", v)
    v.key("m")                        # the character off: the skeleton inside it in view
    hidden = window_pixels(display, tmp_path / "character_hidden.png", v)
    log = v.close()
    (c,) = [c for c in edits["constraints"] if "offset" in c]
    assert c["joint"] == "hand.r" and c["frame"] == frame and np.linalg.norm(c["offset"]) > 0.1, \
        log
    # the mesh on screen is the edit's: its texture where the edited pose projects
    from motionlap.viewer.session import ViewerSession

    edited = ViewerSession(clip, motion, edits, out_dir=tmp_path).outcome.positions[frame]
    there = projected_mask(live, edited, frame, view, saved.shape[:2])
    assert (there ^ where).sum() > 1500                   # the pose changed that much
    red, blue = texture_colours(saved)
    assert ((red | blue) & there).sum() > 6000, log
    assert ((red | blue) & ~there).sum() < 0.02 * ((red | blue) & there).sum(), log
    red, blue = texture_colours(hidden)
    assert ((red | blue) & there).sum() < 500, log       # what is left: the red control point
