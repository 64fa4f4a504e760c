"""The output rule (motionlap.toolkit.io.check_outputs), through every command that writes files.

A refused output: exit status 2, one line on stderr starting ``motionlap: ``,
no traceback, the inputs' bytes unchanged and nothing new in the folder.
"""
import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from helpers import require_extra

from motionlap.toolkit.cli import main
from motionlap.toolkit.errors import MotionlapError
from motionlap.toolkit.io import check_output_folder, check_outputs, write_outputs
from motionlap.toolkit.paths import DATA_DIR

IS_ROOT = hasattr(os, "geteuid") and os.geteuid() == 0


@pytest.fixture
def work(tmp_path, bundled_walk):
    """A folder with the bundled clip, an EDITS.json, the bundled mesh and its skeleton."""
    shutil.copy(bundled_walk, tmp_path / "C.bvh")
    (tmp_path / "E.json").write_text(json.dumps(
        {"constraints": [{"frames": [0, 0], "fixed": True}]}))
    shutil.copy(DATA_DIR / "walk_character.obj", tmp_path / "mesh.obj")
    shutil.copy(DATA_DIR / "walk_character_skeleton.json", tmp_path / "skel.json")
    return tmp_path


def _snapshot(folder: Path) -> dict:
    return {os.path.relpath(os.path.join(d, n), folder):
            (Path(d, n).read_bytes() if os.path.isfile(os.path.join(d, n)) else None)
            for d, dirs, files in os.walk(folder) for n in dirs + files}


def refused(argv, folder: Path, capsys, expect: str | None = None) -> str:
    """Run ``motionlap ARGV``: refused, one line, nothing in ``folder`` changed or added."""
    capsys.readouterr()
    before = _snapshot(folder)
    assert main([os.fspath(a) for a in argv]) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("motionlap: "), err
    assert "Traceback" not in err
    if expect:
        assert expect in err
    assert _snapshot(folder) == before
    return err


def edit(work, *extra):
    return ["edit", work / "C.bvh", "--edits", work / "E.json", "-q", *extra]


# -------------------------------------------------------------------- edit
def test_edit_output_over_an_input(work, capsys):
    refused(edit(work, "-o", work / "C.bvh"), work, capsys, "the output is an input")
    refused(edit(work, "-o", work / "o.bvh", "--positions", work / "C.bvh"), work, capsys,
            "--positions")
    refused(edit(work, "-o", work / "E.json"), work, capsys, "the output is an input")
    refused(edit(work, "-o", work / "o.bvh", "--report", work / "E.json"), work, capsys)
    # the same file by another name: .., a symbolic link, a hard link
    (work / "sub").mkdir()
    refused(edit(work, "-o", work / "sub" / ".." / "C.bvh"), work, capsys, "is an input")
    os.symlink(work / "C.bvh", work / "link.bvh")
    refused(edit(work, "-o", work / "link.bvh"), work, capsys, "is an input")
    os.link(work / "C.bvh", work / "hard.bvh")
    refused(edit(work, "-o", work / "hard.bvh"), work, capsys, "is an input")


def test_edit_two_outputs_one_file(work, capsys):
    refused(edit(work, "-o", work / "o.bvh", "--report", work / "o.bvh"), work, capsys,
            "is also the -o output")
    refused(edit(work, "-o", work / "o.bvh", "--positions", work / "." / "o.bvh"), work, capsys,
            "is also the -o output")


def test_edit_bad_output_names(work, capsys):
    refused(edit(work, "-o", ""), work, capsys, "empty")
    refused(edit(work, "-o", os.fspath(work / "new.bvh") + os.sep), work, capsys, "ends in")
    (work / "dir").mkdir()
    refused(edit(work, "-o", work / "dir"), work, capsys, "is a folder")
    refused(edit(work, "-o", work / "missing" / "o.bvh"), work, capsys, "does not exist")
    refused(edit(work, "-o", work / "C.bvh" / "o.bvh"), work, capsys, "is not a folder")
    refused(edit(work, "-o", work / "o.bvh", "--report", work / "nope" / "r.json"), work, capsys,
            "does not exist")


def test_edit_name_too_long_for_its_temporary(work, capsys):
    name = "a" * 245 + ".bvh"  # 249 bytes: a valid name, but "." + name + ".XXXXXXXX.bvh" is not
    refused(edit(work, "-o", work / name), work, capsys, "too long")
    # the longest that fits is written
    fits = "b" * (255 - len(".." + "x" * 8 + ".bvh") - len(".bvh")) + ".bvh"
    assert main([os.fspath(a) for a in edit(work, "-o", work / fits)]) == 0
    assert (work / fits).is_file()


def test_edit_read_only_folder_and_file(work, capsys, monkeypatch):
    (work / "ro").mkdir()
    (work / "ro.bvh").write_text("old")
    if not IS_ROOT:
        os.chmod(work / "ro", 0o555)
        os.chmod(work / "ro.bvh", 0o444)
        try:
            refused(edit(work, "-o", work / "ro" / "o.bvh"), work, capsys, "not writable")
            refused(edit(work, "-o", work / "ro.bvh"), work, capsys, "read-only")
        finally:
            os.chmod(work / "ro", 0o755)
            os.chmod(work / "ro.bvh", 0o644)
    # as root, os.access says what a user would be told
    real = os.access
    monkeypatch.setattr(os, "access", lambda p, m, **k: False if os.path.basename(
        os.fspath(p)) in ("ro", "ro.bvh") else real(p, m, **k))
    refused(edit(work, "-o", work / "ro" / "o.bvh"), work, capsys, "not writable")
    refused(edit(work, "-o", work / "ro.bvh"), work, capsys, "read-only")


def test_write_error_names_the_file_and_leaves_nothing(work, capsys, monkeypatch):
    def full(*a, **k):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(np, "savez_compressed", full)
    err = refused(edit(work, "-o", work / "o.bvh", "--positions", work / "p.npz"), work, capsys,
                  "No space left on device")
    assert "p.npz" in err


def test_edit_valid_outputs_still_written(work):
    assert main([os.fspath(a) for a in edit(work, "-o", work / "o.bvh", "--report",
                                            work / "r.json", "--positions", work / "p.npz")]) == 0
    assert all((work / n).is_file() for n in ("o.bvh", "r.json", "p.npz"))
    # written again over its own previous output: not an input, allowed
    assert main([os.fspath(a) for a in edit(work, "-o", work / "o.bvh")]) == 0


def test_bench_json_over_its_clip(work, capsys):
    refused(["bench", "--quick", "-q", "--clip", work / "C.bvh", "--json", work / "C.bvh"], work,
            capsys, "is an input")
    refused(["bench", "--quick", "-q", "--json", work / "no" / "b.json"], work, capsys,
            "does not exist")


# ------------------------------------------------------------------- skin
def skin(work, *extra):
    return ["skin", work / "mesh.obj", "--skeleton", work / "skel.json", "--motion",
            work / "C.bvh", *extra]


def test_skin_outputs(work, capsys):
    refused(skin(work, "-o", work / "s.glb", "--cache", work / "C.bvh"), work, capsys,
            "is an input")
    refused(skin(work, "-o", work / "s.glb", "--cache", work / "skel.json"), work, capsys,
            "is an input")
    (work / "dir").mkdir()
    refused(skin(work, "-o", work / "s.glb", "--cache", work / "dir"), work, capsys, "is a folder")
    refused(skin(work, "-o", work / "missing" / "s.glb"), work, capsys, "does not exist")
    refused(skin(work, "-o", ""), work, capsys, "empty")
    refused(skin(work, "-o", os.fspath(work / "s.glb") + "/"), work, capsys, "ends in")
    refused(skin(work, "-o", work / "s.glb", "--cache", work / "missing" / "c.npz"), work, capsys,
            "does not exist")
    refused(skin(work, "-o", work / "s.glb", "--sequence", work / "C.bvh"), work, capsys,
            "is a file")
    # a sequence folder whose frame files would overwrite the mesh
    seq = work / "seq"
    seq.mkdir()
    shutil.copy(work / "mesh.obj", seq / "frame_00000.obj")
    refused(["skin", seq / "frame_00000.obj", "--skeleton", work / "skel.json", "--motion",
             work / "C.bvh", "-o", work / "s.glb", "--sequence", seq], work, capsys,
            "would overwrite the input")


def test_skin_bad_mesh_writes_nothing(work, capsys):
    (work / "bad.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    refused(["skin", work / "bad.obj", "--skeleton", work / "skel.json", "--motion",
             work / "C.bvh", "-o", work / "s.glb", "--cache", work / "c.npz"], work, capsys)


# --------------------------------------------------------------- retarget
def retarget(work, *extra):
    return ["retarget", work / "C.bvh", "--to", work / "skel.json", *extra]


def test_retarget_outputs(work, capsys):
    refused(retarget(work, "-o", work / "C.bvh"), work, capsys, "is an input")
    refused(retarget(work, "-o", work / "r.bvh", "--report", work / "r.bvh"), work, capsys,
            "is also the -o output")
    refused(retarget(work, "-o", work / "r.bvh", "--report", work / "skel.json"), work, capsys,
            "is an input")
    (work / "map.json").write_text("{}")
    refused(retarget(work, "-o", work / "r.bvh", "--report", work / "map.json", "--map",
                     work / "map.json"), work, capsys, "is an input")
    refused(retarget(work, "-o", work / "r.bvh", "--mesh", work / "mesh.obj", "-o",
                     work / "mesh.obj"), work, capsys, "is an input")
    refused(retarget(work, "-o", ""), work, capsys, "empty")
    refused(retarget(work, "-o", work / "missing" / "r.bvh"), work, capsys, "does not exist")


def test_retarget_bad_mesh_writes_nothing(work, capsys):
    (work / "bad.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    refused(retarget(work, "-o", work / "r.bvh", "--report", work / "r.json", "--mesh",
                     work / "bad.obj", "-o", work / "r.glb"), work, capsys, "bad.obj")


# ---------------------------------------------------------- render, view
def test_render_outputs(work, capsys):
    refused(["render", work / "C.bvh", "-o", work / "missing" / "x.png"], work, capsys,
            "does not exist")
    (work / "dir.png").mkdir()
    refused(["render", work / "C.bvh", "-o", work / "dir.png"], work, capsys, "is a folder")
    shutil.copy(work / "E.json", work / "E.png")
    refused(["render", work / "C.bvh", "--edits", work / "E.png", "-o", work / "E.png"], work,
            capsys, "is an input")


def test_view_outputs(work, capsys):
    refused(["view", work / "C.bvh", "--out", work / "E.json"], work, capsys, "is a file")
    refused(["view", work / "C.bvh", "--out", work / "C.bvh"], work, capsys)
    # --edits is a file the session writes over (its autosave)
    shutil.copy(work / "E.json", work / "C.autosave.json")
    refused(["view", work / "C.bvh", "--edits", work / "C.autosave.json"], work, capsys,
            "is an input")


# -------------------------------------------------------- compare, evaluate
def test_compare_and_evaluate_folders(work, capsys):
    refused(["compare", work / "C.bvh", "--edits", work / "E.json", "-o", work / "E.json"], work,
            capsys, "is a file")
    shutil.copy(work / "E.json", work / "summary.json")
    refused(["compare", work / "C.bvh", "--edits", work / "summary.json", "-o", work], work,
            capsys, "would overwrite the input")
    refused(["evaluate", "-o", work / "C.bvh"], work, capsys, "is a file")


# ---------------------------------------------------------- the functions
def test_check_outputs_directly(work):
    check_outputs([(None, "-o"), (os.fspath(work / "a.bvh"), "-o")], [None, work / "C.bvh"])
    with pytest.raises(MotionlapError, match="is an input"):
        check_outputs([(work / "C.bvh", "-o")], [work / "C.bvh"])
    # made by the caller (batch: OUT/<target>/)
    check_outputs([(work / "new" / "deep" / "a.bvh", "-o")], make_folders=True)
    with pytest.raises(MotionlapError, match="does not exist"):
        check_outputs([(work / "new" / "a.bvh", "-o")])
    check_output_folder(work / "new" / "seq", "--sequence", [work / "C.bvh"])
    assert not (work / "new").exists()


def test_write_outputs_callable_payload(work):
    write_outputs([(os.fspath(work / "a.npz"), lambda fh: np.savez(fh, x=np.arange(3)))])
    assert np.load(work / "a.npz")["x"].tolist() == [0, 1, 2]
    assert sorted(os.listdir(work)) == sorted(["C.bvh", "E.json", "mesh.obj", "skel.json",
                                               "a.npz"])


# ------------------------------------------------------------------ batch
def test_batch_job_output_over_its_clip(work, capsys):
    require_extra("distributed", "batch")
    (work / "E").mkdir()
    shutil.copy(work / "C.bvh", work / "E" / "C.bvh")
    # the job's output OUT/<edits name>/<clip name> is the clip itself
    refused(["batch", "edit", work / "E" / "C.bvh", "--edits", work / "E.json", "--out", work,
             "-q"], work, capsys, "the output is an input")


def test_an_error_of_the_machine_is_one_line(bundled_walk, capsys, monkeypatch):
    """An OSError no reader caught (a full disk in a plot writer...): one line, exit 2."""
    import errno

    import motionlap.toolkit.commands

    def full_disk(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device", "/out/plot.png")

    monkeypatch.setattr(motionlap.toolkit.commands, "clip_info", full_disk)
    assert main(["info", str(bundled_walk)]) == 2
    err = capsys.readouterr().err
    assert err == "motionlap: /out/plot.png: No space left on device\n"
