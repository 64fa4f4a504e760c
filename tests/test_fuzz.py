"""A seeded, bounded mutation fuzzer over the readers and the output rule, through the CLI.

Every case runs a command on a mutated input (a BVH, an EDITS.json, a SKELETON.json, an OBJ,
an output path) and checks the contract: exit status 0 or 2, and on 2 exactly one line
``motionlap: ...`` on stderr; no exception escapes, no case takes more than
:data:`CASE_SECONDS`, the inputs are never changed, a failed run leaves no output, and every
JSON written is strict JSON (no NaN). ``MOTIONLAP_FUZZ_CASES`` sets the cases per reader
(default 80: about 300 in all; thousands for a long run), ``MOTIONLAP_FUZZ_SEED`` the seed.
"""
from __future__ import annotations

import contextlib
import io
import json
import os
import random
import shutil
import signal
from pathlib import Path

import pytest

from helpers import require_extra

from motionlap.toolkit.bvh import bvh_text, read_bvh
from motionlap.toolkit.cli import main

CASES = int(os.environ.get("MOTIONLAP_FUZZ_CASES", "80"))
SEED = int(os.environ.get("MOTIONLAP_FUZZ_SEED", "1"))
CASE_SECONDS = 20
FRAMES = 12   # a short clip: the solver runs on every case

INTERESTING = ["", "0", "-0", "1", "-1", "1e300", "-1e300", "1e-320", "nan", "inf", "-inf",
               "NaN", "\u00b3", "9" * 400, "{", "}", "[", "]", ":", ",", "\t", "\ufeff",
               "CHANNELS", "JOINT", "End Site", "OFFSET", "MOTION", "Frames:", "Frame Time:",
               "ROOT", "Xrotation", "Yposition", "\x00", "\u00e9", "3", "7", "-"]
JSON_VALUES = [None, True, False, 0, -1, 1e308, -1e308, 1e-320, 10 ** 400, "", "x", [], {},
               [[[[[[[[]]]]]]]], {"a": {"b": {"c": {}}}}, "LeftFoot", "Nope", [0, 0], [0, 1e9],
               [1, 0], [0.0, 1.0, 2.0], "nan", 2 ** 63, -(2 ** 63), 0.5]


class CaseTimeout(Exception):
    pass


@contextlib.contextmanager
def time_limit(seconds: int):
    def expire(signum, frame):
        raise CaseTimeout(f"no answer in {seconds} s")

    old = signal.signal(signal.SIGALRM, expire)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def strict_json(text: str):
    def refuse(name):
        raise ValueError(f"non-standard JSON constant {name}")
    return json.loads(text, parse_constant=refuse)


def run_cli(args: list[str]) -> tuple[int | None, str, str, str | None]:
    """(exit status, stdout, stderr, what went wrong outside the contract or None)."""
    out, err = io.StringIO(), io.StringIO()
    try:
        with time_limit(CASE_SECONDS), contextlib.redirect_stdout(out), \
                contextlib.redirect_stderr(err):
            rc = main(args)
    except SystemExit as e:       # argparse: exit 2 with its usage lines is its own contract
        return int(e.code or 0), out.getvalue(), err.getvalue(), None if e.code == 2 else \
            f"SystemExit {e.code}"
    except BaseException as e:    # noqa: BLE001  an escaped exception breaks the contract
        return None, out.getvalue(), err.getvalue(), f"{type(e).__name__}: {e}"[:300]
    return rc, out.getvalue(), err.getvalue(), None


def contract(args, inputs: list[Path], outputs: list[Path], folder: Path) -> str | None:
    """Run one case; None when the contract held, else what broke."""
    before = {p: p.read_bytes() for p in inputs if p.is_file()}
    listing = set(folder.iterdir())
    rc, out, err, broken = run_cli(args)
    if broken:
        return broken
    if rc not in (0, 2):
        return f"exit {rc}"
    if any(p.read_bytes() != b for p, b in before.items()):
        return "an input changed"
    new = set(folder.iterdir()) - listing
    if rc == 2:
        lines = err.strip("\n").split("\n")
        if "usage:" not in err and (len(lines) != 1 or not lines[0].startswith("motionlap: ")):
            return f"not one motionlap: line: {err[:300]!r}"
        if new:
            return f"a failed run left {sorted(p.name for p in new)}"
    else:
        for p in outputs:
            if p.suffix == ".json" and p.exists():
                try:
                    strict_json(p.read_text())
                except ValueError as e:
                    return f"{p.name}: {e}"
        if "--json" in args:
            try:
                strict_json(out)
            except ValueError as e:
                return f"info --json: {e}"
        for p in new:
            p.unlink() if p.is_file() else None
    return None


def mutate_text(text: str, rng: random.Random) -> tuple[str, str]:
    """One random mutation of a text: (new text, what was done)."""
    lines = text.split("\n")
    kind = rng.choice(["token", "token", "token", "delete", "duplicate", "swap", "truncate",
                       "bytes", "whitespace"])
    i = rng.randrange(len(lines))
    if kind == "token":          # half the time a number: the readers' ranges and counts
        numeric = [k for k, ln in enumerate(lines)
                   if any(w.lstrip("-").replace(".", "", 1).isdigit() for w in ln.split())]
        if numeric and rng.random() < 0.5:
            i = rng.choice(numeric)
        words = lines[i].split(" ")
        j = rng.randrange(len(words))
        words[j] = rng.choice(INTERESTING)
        lines[i] = " ".join(words)
    elif kind == "delete":
        del lines[i]
    elif kind == "duplicate":
        lines.insert(i, lines[i])
    elif kind == "swap":
        k = rng.randrange(len(lines))
        lines[i], lines[k] = lines[k], lines[i]
    elif kind == "truncate":
        cut = rng.randrange(len(text))
        return text[:cut], f"truncated at {cut}"
    elif kind == "bytes":
        pos = rng.randrange(len(text))
        junk = "".join(chr(rng.randrange(1, 0x2FF)) for _ in range(rng.randrange(1, 8)))
        return text[:pos] + junk + text[pos:], f"inserted {junk!r} at {pos}"
    else:
        lines[i] = lines[i].replace(" ", rng.choice(["\t", "  ", " \t "]))
    return "\n".join(lines), f"{kind} at line {i + 1}"


def mutate_json(doc, rng: random.Random):
    """One random value, key or structure of a JSON document replaced: (doc, what)."""
    doc = json.loads(json.dumps(doc))
    paths = []

    def walk(node, path):
        paths.append(path)
        if isinstance(node, dict):
            for k, v in node.items():
                walk(v, path + [k])
        elif isinstance(node, list):
            for k, v in enumerate(node):
                walk(v, path + [k])
    walk(doc, [])
    path = rng.choice(paths[1:] or paths)
    parent = doc
    for k in path[:-1]:
        parent = parent[k]
    kind = rng.choice(["value", "value", "value", "delete", "unknown key", "deep"])
    if not path:
        return rng.choice(JSON_VALUES), "the whole document"
    if kind == "delete" and isinstance(parent, dict):
        del parent[path[-1]]
    elif kind == "unknown key" and isinstance(parent, dict):
        parent["zz_" + str(rng.randrange(100))] = 1
    elif kind == "deep":     # spliced into the text by dump_json: json.dumps would recurse
        parent[path[-1]] = f"@@DEEP{rng.choice([50, 500, 5000])}@@"
    else:
        parent[path[-1]] = rng.choice(JSON_VALUES)
    return doc, f"{kind} at {path}"


def dump_json(doc) -> str:
    """``doc`` as text, with the deep nestings :func:`mutate_json` asked for spliced in."""
    import re

    text = json.dumps(doc, indent=1)
    return re.sub(r'"@@DEEP(\d+)@@"', lambda m: "[" * int(m.group(1)) + "0" +
                  "]" * int(m.group(1)), text)


@pytest.fixture(scope="module")
def small_clip(tmp_path_factory, bundled_walk) -> Path:
    folder = tmp_path_factory.mktemp("fuzz-clip")
    path = folder / "small.bvh"
    path.write_text(bvh_text(read_bvh(bundled_walk).slice(0, FRAMES)))
    return path


def report(name: str, failures: list[str], cases: int) -> None:
    print(f"fuzz {name}: {cases} cases, contract held in {cases - len(failures)}")
    assert not failures, f"{len(failures)} of {cases} broke the contract:\n" + \
        "\n".join(failures[:15])


def test_fuzz_bvh_reader(small_clip, tmp_path):
    rng = random.Random(SEED)
    base = small_clip.read_text()
    edits = tmp_path / "pin.json"
    edits.write_text(json.dumps({"constraints": [{"frames": [0, 0], "fixed": True}]}))
    failures = []
    for case in range(CASES):
        text, what = mutate_text(base, rng)
        clip = tmp_path / "c.bvh"
        clip.write_bytes(text.encode("utf-8", "surrogatepass"))
        out = tmp_path / "o.bvh"
        command = [["info", str(clip), "--json"],
                   ["edit", str(clip), "--edits", str(edits), "-o", str(out), "-q"]][case % 2]
        broke = contract(command, [clip, edits], [out], tmp_path)
        if broke:
            failures.append(f"case {case} ({what}; {command[0]}): {broke}")
        for p in (clip, out):
            p.unlink(missing_ok=True)
    report("BVH", failures, CASES)


def test_fuzz_edits_reader(small_clip, tmp_path):
    rng = random.Random(SEED + 1)
    doc = {"frames": [0, FRAMES - 1], "weights": {"laplacian": 1, "position": 10, "distance": 20},
           "temporal": {"alpha": 10, "beta": 5, "uniform": False}, "rotation": "slerp",
           "iterations": 5, "tolerance": 1e-5,
           "constraints": [{"joint": "RightFoot", "frame": 5, "offset": [0, 1, 0]},
                           {"joint": "LeftFoot", "frames": [0, 3], "fixed": True},
                           {"frames": [0, 0], "fixed": True},
                           {"frame": 8, "rotate": {"axis": [0, 1, 0], "degrees": 20,
                                                   "pivot": "Hips"}},
                           {"joint": "Head", "frame": 6, "position": [0, 30, 0],
                            "weight": 5}],
           "distances": [{"a": ["LeftHand", 4], "b": ["RightHand", 4], "length": 3}]}
    failures = []
    for case in range(CASES):
        if case % 4 == 3:
            text, what = mutate_text(json.dumps(doc, indent=1), rng)
        else:
            mutated, what = mutate_json(doc, rng)
            text = dump_json(mutated)
        edits = tmp_path / "e.json"
        edits.write_text(text)
        out, rep = tmp_path / "o.bvh", tmp_path / "r.json"
        broke = contract(["edit", str(small_clip), "--edits", str(edits), "-o", str(out),
                          "--report", str(rep), "-q"], [small_clip, edits], [out, rep], tmp_path)
        if broke:
            failures.append(f"case {case} ({what}): {broke}")
        for p in (edits, out, rep):
            p.unlink(missing_ok=True)
    report("EDITS.json", failures, CASES)


def test_fuzz_skeleton_reader(small_clip, tmp_path):
    from motionlap.toolkit.paths import DATA_DIR

    rng = random.Random(SEED + 2)
    doc = json.loads((DATA_DIR / "walk_character_skeleton.json").read_text())
    failures = []
    cases = max(CASES // 4, 5)          # each case retargets: fewer of them
    for case in range(cases):
        mutated, what = mutate_json(doc, rng)
        target = tmp_path / "s.json"
        target.write_text(dump_json(mutated))
        out = tmp_path / "o.bvh"
        broke = contract(["retarget", str(small_clip), "--to", str(target), "-o", str(out)],
                         [small_clip, target], [out], tmp_path)
        if broke:
            failures.append(f"case {case} ({what}): {broke}")
        for p in (target, out):
            p.unlink(missing_ok=True)
    report("SKELETON.json", failures, cases)


def mesh_contract(path: Path) -> str | None:
    """The mesh reader's contract on one file: a mesh, or one clear error."""
    from motionlap.skinning.mesh_io import load_mesh
    from motionlap.toolkit.errors import MotionlapError

    try:
        with time_limit(CASE_SECONDS):
            load_mesh(path)
    except MotionlapError as e:
        return "a message of several lines" if "\n" in e.format() else None
    except BaseException as e:   # noqa: BLE001  an escaped exception breaks the contract
        return f"{type(e).__name__}: {e}"[:300]
    return None


def test_fuzz_obj_reader(tmp_path):
    require_extra("trimesh", "skinning")
    from motionlap.toolkit.paths import DATA_DIR

    rng = random.Random(SEED + 3)
    lines = (DATA_DIR / "walk_character.obj").read_text().split("\n")
    base = "\n".join(lines[:400] + [ln for ln in lines if ln.startswith("f ")][:200])
    failures = []
    for case in range(CASES):
        text, what = mutate_text(base, rng)
        mesh = tmp_path / "m.obj"
        mesh.write_text(text, errors="surrogatepass")
        broke = mesh_contract(mesh)
        if broke:
            failures.append(f"case {case} ({what}): {broke}")
    report("OBJ", failures, CASES)


def mutate_bytes(base: bytes, rng: random.Random) -> tuple[bytes, str]:
    """One bit flipped, the file cut short, or 8 bytes zeroed: (data, what)."""
    data = bytearray(base)
    kind = rng.choice(["flip", "truncate", "zero"])
    pos = rng.randrange(len(data))
    if kind == "flip":
        data[pos] ^= 1 << rng.randrange(8)
    elif kind == "truncate":
        data = data[:pos]
    else:
        data[pos:pos + 8] = bytes(8)
    return bytes(data), f"{kind} at {pos}"


def test_fuzz_glb_mesh_reader(tmp_path):
    """Byte-level mutations of a binary glTF mesh: a mesh or one clear error."""
    trimesh = require_extra("trimesh", "skinning")

    rng = random.Random(SEED + 5)
    base = trimesh.creation.box().export(file_type="glb")
    failures = []
    cases = max(CASES // 2, 10)
    for case in range(cases):
        data, what = mutate_bytes(base, rng)
        mesh = tmp_path / "m.glb"
        mesh.write_bytes(data)
        broke = mesh_contract(mesh)
        if broke:
            failures.append(f"case {case} ({what}): {broke}")
    report("GLB", failures, cases)


def test_fuzz_output_paths(small_clip, tmp_path):
    """Hostile output paths on `edit`: never an input overwritten, never a traceback."""
    rng = random.Random(SEED + 4)
    edits = tmp_path / "lift.json"   # the edit changes the clip: an overwrite would show
    edits.write_text(json.dumps({"constraints": [
        {"frames": [0, 0], "fixed": True},
        {"joint": "RightFoot", "frame": 6, "offset": [0.0, 1.0, 0.0]}]}))
    ro = tmp_path / "readonly"
    ro.mkdir()
    ro.chmod(0o555)
    choices = [str(small_clip), str(edits), str(tmp_path), "", str(tmp_path / "new.bvh") + "/",
               str(tmp_path / "missing" / "o.bvh"), str(tmp_path / ("x" * 300 + ".bvh")),
               str(tmp_path / ("y" * 240 + ".bvh")), str(ro / "o.bvh"),
               str(tmp_path / "o.bvh"), str(tmp_path / "r.json")]
    failures = []
    cases = max(CASES // 2, 11)
    for case in range(cases):
        out = choices[case % len(choices)] if case < len(choices) else rng.choice(choices)
        rep = rng.choice(choices + [None, None])
        args = ["edit", str(small_clip), "--edits", str(edits), "-o", out, "-q"] + \
            (["--report", rep] if rep is not None else [])
        outputs = [Path(p) for p in (out, rep) if p]
        broke = contract(args, [small_clip, edits], outputs, tmp_path)
        if broke:
            failures.append(f"case {case} (-o {out[-40:]!r} --report {str(rep)[-40:]!r}): "
                            f"{broke}")
        for p in (tmp_path / "o.bvh", tmp_path / "r.json"):
            p.unlink(missing_ok=True)
    ro.chmod(0o755)
    report("output paths", failures, cases)


def test_fuzz_rigged_character_reader(characters_dir, small_clip, tmp_path):
    """KayKit's .gltf with one value, key or structure of its document replaced, and
    CesiumMan's GLB with its bytes flipped, truncated or zeroed: `info` and `retarget` either
    work or print one line and write nothing."""
    import shutil

    rng = random.Random(SEED + 11)
    for f in (characters_dir / "kaykit_manny").iterdir():
        shutil.copy(f, tmp_path / f.name)
    gltf = tmp_path / "manny_med_mod.gltf"
    base_doc = json.loads(gltf.read_text())
    base_glb = (characters_dir / "cesium_man" / "CesiumMan.glb").read_bytes()
    failures = []
    cases = max(CASES // 2, 10)
    out = tmp_path / "o.glb"
    for case in range(cases):
        if case % 2 == 0:
            doc, what = mutate_json(base_doc, rng)
            gltf.write_text(dump_json(doc))
            character = gltf
        else:
            data, what = mutate_bytes(base_glb, rng)
            character = tmp_path / "c.glb"
            character.write_bytes(data)
        command = [["info", str(character), "--json"],
                   ["retarget", str(small_clip), "--to", str(character), "-o", str(out)]][
            (case // 2) % 2]
        broke = contract(command, [character, small_clip], [out], tmp_path)
        if broke:
            failures.append(f"case {case} ({what}; {command[0]}): {broke}")
        out.unlink(missing_ok=True)
    report("rigged glTF", failures, cases)


def test_fuzz_fbx_reader(characters_dir, small_clip, tmp_path):
    """The shared FBX files (binary 7.4 and 7.5, ASCII 6.1) with their bytes flipped, cut
    short or zeroed: `info`, reading the take as a clip and `retarget` onto it either work
    or print one line and write nothing (ufbx, through its binding, never crashes the
    process)."""
    require_extra("ufbx", "fbx")
    rng = random.Random(SEED + 17)
    bases = [(characters_dir / "fbx" / name).read_bytes()
             for name in ("maya_character_7500_binary.fbx", "maya_character_6100_ascii.fbx",
                          "blender_293_barbarian_7400_binary.fbx")]
    failures = []
    cases = max(CASES // 2, 10)
    out, bvh = tmp_path / "o.glb", tmp_path / "o.bvh"
    for case in range(cases):
        data, what = mutate_bytes(bases[case % len(bases)], rng)
        character = tmp_path / "c.fbx"
        character.write_bytes(data)
        command = [["info", str(character)],
                   ["retime", str(character), "--speed", "2", "-o", str(bvh)],
                   ["retarget", str(small_clip), "--to", str(character), "-o", str(out)]][
            case % 3]
        broke = contract(command, [character, small_clip], [out, bvh], tmp_path)
        if broke:
            failures.append(f"case {case} ({what}; {command[0]}): {broke}")
        out.unlink(missing_ok=True)
        bvh.unlink(missing_ok=True)
    report("FBX", failures, cases)


def _glb_parts(data: bytes) -> tuple[dict, bytes]:
    import struct

    n = struct.unpack_from("<I", data, 12)[0]
    return json.loads(data[20:20 + n]), data[20 + n:]


def _glb(doc: dict, rest: bytes) -> bytes:
    import struct

    text = json.dumps(doc, allow_nan=True).encode()
    text += b" " * (-len(text) % 4)
    body = struct.pack("<II", len(text), 0x4E4F534A) + text + rest
    return struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body


def test_fuzz_gltf_clip_reader(characters_dir, tmp_path):
    """A glTF animation library (KayKit's) with one value, key or structure of its JSON
    replaced: `info CLIP#NAME` and `edit` either work or print one line, write nothing."""
    rng = random.Random(SEED + 12)
    base, rest = _glb_parts((characters_dir / "kaykit_manny" / "Med_General_anim.glb")
                            .read_bytes())
    # the animation read: the first (a mutation may rename it; the reader then says so)
    name = base["animations"][0]["name"]
    edits = tmp_path / "pin.json"
    edits.write_text('{"constraints": [{"frames": [0, 0], "fixed": true}]}')
    failures = []
    cases = max(CASES // 2, 10)
    clip, out = tmp_path / "anim.glb", tmp_path / "o.bvh"
    for case in range(cases):
        doc, what = mutate_json(base, rng)
        clip.write_bytes(_glb(doc, rest))
        command = [["info", f"{clip}#{name}", "--json"],
                   ["edit", f"{clip}#{name}", "--edits", str(edits), "-o", str(out), "-q"]][
            case % 2]
        broke = contract(command, [clip, edits], [out], tmp_path)
        if broke:
            failures.append(f"case {case} ({what}; {command[0]}): {broke}")
        out.unlink(missing_ok=True)
    report("glTF clips", failures, cases)


def test_fuzz_asf_amc_reader(mocap_dir, tmp_path):
    """CMU's 11.asf and 11_01.amc (its first frames) with characters, lines or numbers
    changed: `info` either works or prints one line, writes nothing."""
    rng = random.Random(SEED + 13)
    asf_text = (mocap_dir / "asfamc" / "11.asf").read_text()
    amc_lines = (mocap_dir / "asfamc" / "11_01.amc").read_text().splitlines()
    head = next(i for i, line in enumerate(amc_lines) if line.strip().isdigit())
    per_frame = next(i for i, line in enumerate(amc_lines[head + 1:]) if line.strip().isdigit())
    amc_text = "\n".join(amc_lines[:head + (per_frame + 1) * FRAMES]) + "\n"
    failures = []
    cases = max(CASES // 2, 10)
    asf, amc = tmp_path / "11.asf", tmp_path / "11_01.amc"
    for case in range(cases):
        asf.write_text(asf_text)
        amc.write_text(amc_text)
        target = asf if case % 2 else amc
        text, what = mutate_text(target.read_text(), rng)
        target.write_text(text)
        broke = contract(["info", str(amc)], [asf, amc], [], tmp_path)
        if broke:
            failures.append(f"case {case} ({target.name}: {what}): {broke}")
    report("ASF/AMC", failures, cases)


def test_fuzz_jobs_file_reader(small_clip, tmp_path):
    """A JOBS.json of an edit and a retarget with fields changed, or its text: `batch` either
    runs (exit 0, or 1 when a job failed: its record says why) or prints one line and starts
    nothing; the output folder holds nothing of a refused file."""
    require_extra("distributed", "batch")
    rng = random.Random(SEED + 17)
    clip = tmp_path / "walk.bvh"
    clip.write_bytes(small_clip.read_bytes())
    edits, lift = tmp_path / "e.json", tmp_path / "lift.json"
    edits.write_text(json.dumps({"constraints": [{"frames": [0, 0], "fixed": True}]}))
    lift.write_text(json.dumps({"constraints": [
        {"joint": "RightFoot", "frame": 5, "offset": [0, 1, 0]}]}))
    doc = {"jobs": [{"edit": {"clip": "walk.bvh", "edits": "e.json", "scale": 1.0,
                              "up": "+Y"}},
                    {"edit": {"clip": "walk.bvh", "edits": "lift.json"}}]}
    failures = []
    cases = max(CASES // 4, 8)              # a job file that holds starts a Dask cluster
    for case in range(cases):
        if case % 4 == 3:
            text, what = mutate_text(json.dumps(doc, indent=1), rng)
        else:
            mutated, what = mutate_json(doc, rng)
            text = dump_json(mutated)
        jobs = tmp_path / "jobs.json"
        jobs.write_text(text)
        out = tmp_path / "out"
        before = {p: p.read_bytes() for p in (clip, edits, lift, jobs)}
        rc, _, err, broken = run_cli(["batch", str(jobs), "--out", str(out), "--workers", "1",
                                      "-q"])
        lines = err.strip("\n").split("\n")
        if broken:
            failures.append(f"case {case} ({what}): {broken}")
        elif rc not in (0, 1, 2):
            failures.append(f"case {case} ({what}): exit {rc}")
        elif any(p.read_bytes() != b for p, b in before.items()):
            failures.append(f"case {case} ({what}): an input changed")
        elif rc == 2 and "usage:" not in err and (
                len(lines) != 1 or not lines[0].startswith("motionlap: ")):
            failures.append(f"case {case} ({what}): not one motionlap: line: {err[:300]!r}")
        elif rc == 2 and out.exists() and any(out.rglob("*")):
            failures.append(f"case {case} ({what}): a refused job file left "
                            f"{sorted(p.name for p in out.rglob('*'))}")
        elif rc in (0, 1):
            try:
                strict_json((out / "batch.json").read_text())
            except (OSError, ValueError) as e:
                failures.append(f"case {case} ({what}): batch.json: {e}")
        if os.environ.get("MOTIONLAP_FUZZ_VERBOSE"):
            print(case, what, rc, lines[-1][:120])
        shutil.rmtree(out, ignore_errors=True)
    report("JOBS.json", failures, cases)
