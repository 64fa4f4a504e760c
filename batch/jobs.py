"""Jobs of ``motionlap batch``: plain JSON-ready dicts, their content hash, and running one.

A job is ``{"id", "kind", "inputs": {name: path}, "params": {...}, "outputs":
{name: path}}`` with ``kind`` one of :data:`KINDS`. :func:`run_job` runs on a
Dask worker and returns a record (status, one-line error, seconds, metrics);
it never raises for bad input, so one corrupt clip does not stop the others.
Outputs are written atomically by the commands' own functions, so a worker
that dies mid-job leaves at most a hidden temporary file (removed by the
runner), never a truncated output.
"""
from __future__ import annotations

import hashlib
import json
import os
import socket
import stat
import tempfile
import time
from pathlib import Path

from motionlap.toolkit.errors import MotionlapError

#: The whole-clip edits (:mod:`motionlap.toolkit.clip_commands`), one clip in (stitch: two or
#: more), one BVH out.
CLIP_EDITS = ("mirror", "retime", "loop", "stitch", "path")
KINDS = ("edit", "retarget", "skin", "render", *CLIP_EDITS)
#: bumped when a job's outputs would change for the same inputs and settings
JOB_FORMAT = 1


def _stem(path: str) -> str:
    return Path(path).stem


def edit_job(clip: str, edits: str, out_dir: str, scale: float = 1.0, up: str = "+Y") -> dict:
    """``motionlap edit CLIP --edits EDITS -o OUT/<edits>/<clip>.bvh``."""
    out = os.path.join(out_dir, _stem(edits), _stem(clip) + ".bvh")
    return {"id": f"edit:{_stem(edits)}/{_stem(clip)}", "kind": "edit",
            "inputs": {"clip": clip, "edits": edits}, "params": {"scale": scale, "up": up},
            "outputs": {"bvh": out}}


def retarget_job(clip: str, target: str, out_dir: str, scale: float = 1.0,
                 mesh: str | None = None, method: str = "bbw", up: str = "+Y") -> dict:
    """``motionlap retarget CLIP --to TARGET -o OUT/<target>/<clip>.bvh [--mesh M -o ....glb]``.

    A rigged character target (``.glb``, ``.gltf``, ``.vrm``) also writes
    ``OUT/<target>/<clip>.glb``: the character with the clip's animation.
    """
    from motionlap.skinning.rig import RIG_EXTENSIONS

    base = os.path.join(out_dir, _stem(target), _stem(clip))
    inputs, outputs = {"clip": clip, "target": target}, {"bvh": base + ".bvh"}
    params = {"scale": scale, "up": up}
    if os.path.splitext(target)[1].lower() in RIG_EXTENSIONS:
        outputs["glb"] = base + ".glb"
    elif mesh:
        inputs["mesh"], outputs["glb"], params["method"] = mesh, base + ".glb", method
    return {"id": f"retarget:{_stem(target)}/{_stem(clip)}", "kind": "retarget",
            "inputs": inputs, "params": params, "outputs": outputs}


def skin_job(mesh: str, skeleton: str, motion: str, out_dir: str,
             method: str = "bbw") -> dict:
    """``motionlap skin MESH --skeleton S --motion M -o OUT/<skeleton>/<motion>.glb``."""
    out = os.path.join(out_dir, _stem(skeleton), _stem(motion) + ".glb")
    return {"id": f"skin:{_stem(skeleton)}/{_stem(motion)}", "kind": "skin",
            "inputs": {"mesh": mesh, "skeleton": skeleton, "motion": motion},
            "params": {"method": method}, "outputs": {"glb": out}}


def render_job(clip: str, out_dir: str, edits: str | None = None, fmt: str = "png",
               width: int = 1280, height: int = 720, scale: float = 1.0) -> dict:
    """``motionlap render CLIP [--edits E] -o OUT/<edits or render>/<clip>.png|mp4``."""
    group = _stem(edits) if edits else "render"
    out = os.path.join(out_dir, group, f"{_stem(clip)}.{fmt}")
    inputs = {"clip": clip, **({"edits": edits} if edits else {})}
    return {"id": f"render:{group}/{_stem(clip)}.{fmt}", "kind": "render", "inputs": inputs,
            "params": {"width": width, "height": height, "scale": scale},
            "outputs": {fmt: out}}


def clip_edit_job(kind: str, clips: list[str], out_dir: str, params: dict,
                  path: str | None = None) -> dict:
    """``motionlap KIND CLIPS -o OUT/<kind>/<clip>.bvh`` for a whole-clip edit
    (:data:`CLIP_EDITS`; a stitch's output is named ``<clip1>+<clip2>...``, a loop's
    ``<clip>.A-B``, a retime's ``<clip>.x<speed>`` or ``<clip>.<duration>s``); ``params`` are
    the command's options by their function's names (``speed``, ``frames``, ``search``,
    ``blend``, ``keep_frames``, ``scale``, ``up``), ``path`` a path's PATH.json."""
    stem = "+".join(_stem(c) for c in clips)
    # two loops or speeds of one clip are two outputs
    if "frames" in params:
        stem += "." + str(params["frames"]).replace(":", "-")
    if "speed" in params or "duration" in params:
        stem += f".x{params['speed']:g}" if "speed" in params else f".{params['duration']:g}s"
    inputs = {f"clip{i:03d}": c for i, c in enumerate(clips)} if kind == "stitch" else \
        {"clip": clips[0]}
    if path is not None:
        inputs["path"] = path
    return {"id": f"{kind}:{stem}", "kind": kind, "inputs": inputs, "params": dict(params),
            "outputs": {"bvh": os.path.join(out_dir, kind, stem + ".bvh")}}


def file_digest(path: str) -> str:
    """sha256 of a file's bytes (a missing file hashes as such: its job will fail anyway)."""
    h = hashlib.sha256()
    try:
        if not stat.S_ISREG(os.stat(path).st_mode):   # a FIFO would block the read
            return "not a regular file"
        with open(path, "rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                h.update(block)
    except OSError as e:
        return f"unreadable:{e.strerror}"
    return h.hexdigest()


def job_key(job: dict) -> str:
    """Content hash of a job: its kind, settings, output names and its inputs' bytes."""
    doc = {"format": JOB_FORMAT, "kind": job["kind"], "params": job["params"],
           "inputs": {k: file_digest(v) for k, v in sorted(job["inputs"].items())},
           "outputs": {k: os.path.abspath(v) for k, v in sorted(job["outputs"].items())}}
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()


# ------------------------------------------------------------------ on a worker
def _run_edit(inputs: dict, params: dict, outputs: dict) -> dict:
    from motionlap.toolkit.commands import edit_files

    report = edit_files(inputs["clip"], inputs["edits"], outputs["bvh"], up=params["up"],
                        scale=params["scale"])
    skate = report["metrics"]["foot_skate"]
    return {"rde": report["bvh"]["rde"], "target_error": report["target_error_relative_max"],
            "foot_skate": sum(m["travel_after"] for m in skate.values())}


def _run_retarget(inputs: dict, params: dict, outputs: dict) -> dict:
    from motionlap.skinning.files import retarget_files

    files = [outputs["bvh"]] + ([outputs["glb"]] if "glb" in outputs else [])
    meshes = [inputs["mesh"]] if "mesh" in inputs else []
    report = retarget_files([inputs["clip"]], [inputs["target"]], files, meshes,
                            params.get("method", "bbw"), scale=params["scale"], up=params["up"],
                            quiet=True)
    contacts = report["characters"][0]["contacts"]
    return {"rde": report["rde"], "target_error": None,
            "foot_skate": sum(m["retargeted"]["travel"] for m in contacts.values())}


def _run_skin(inputs: dict, params: dict, outputs: dict) -> dict:
    from motionlap.skinning.files import skin

    skin(inputs["mesh"], inputs["skeleton"], inputs["motion"], outputs["glb"],
         method=params["method"], quiet=True)
    return {}


def _run_render(inputs: dict, params: dict, outputs: dict) -> dict:
    from motionlap.viewer.render import render_file

    (output,) = outputs.values()
    render_file(inputs["clip"], output, inputs.get("edits"), params["width"], params["height"],
                scale=params["scale"])
    return {}


def _clip_edit_runner(kind: str):
    """The runner of a whole-clip edit: its file function, the clip's RDE as the metric
    where the edit solves (mirror and retime keep the bones exactly)."""
    def run(inputs: dict, params: dict, outputs: dict) -> dict:
        from motionlap.toolkit import clip_commands as C

        out = outputs["bvh"]
        if kind == "stitch":
            done = C.stitch_files([inputs[k] for k in sorted(inputs)], out, **params)
            return {"rde": max((s["rde"] for s in done["seams"]), default=None)}
        if kind == "path":
            done = C.path_file(inputs["clip"], out, inputs["path"], **params)
        else:
            done = {"mirror": C.mirror_file, "retime": C.retime_file,
                    "loop": C.loop_file}[kind](inputs["clip"], out, **params)
        return {"rde": done.get("rde")}
    return run


RUNNERS = {"edit": _run_edit, "retarget": _run_retarget, "skin": _run_skin,
           "render": _run_render, **{k: _clip_edit_runner(k) for k in CLIP_EDITS}}


def _one_line(e: BaseException) -> str:
    if isinstance(e, MotionlapError):
        return e.format()
    text = " ".join(str(e).split())
    return f"internal error: {type(e).__name__}: {text}"[:500]


#: The folder of a batch's output where each finished job leaves its record (read by the next
#: run, so that a job finished after the last summary was written is not redone).
FINISHED_DIR = "batch.finished"


def job_record(job: dict, key: str, result: dict) -> dict:
    """The record of a job in ``batch.json``: the job, its key, and what running it gave."""
    out = {"id": job["id"], "kind": job["kind"], "key": key, "inputs": job["inputs"],
           "params": job["params"], "outputs": job["outputs"]}
    out.update({k: v for k, v in result.items() if k != "files"})
    if out["status"] != "ok":
        out["outputs"] = {}
    return out


def finished_records(folder: str) -> list[dict]:
    """The records finished jobs left in ``folder`` (unreadable ones skipped: redone)."""
    out = []
    try:
        names = sorted(os.listdir(folder))
    except OSError:
        return out
    for name in names:
        if not name.endswith(".json"):
            continue
        try:
            rec = json.loads(Path(folder, name).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        if isinstance(rec, dict) and isinstance(rec.get("id"), str) and \
                isinstance(rec.get("key"), str) and rec.get("status") == "ok":
            out.append(rec)
    return out


def run_job(job: dict, shipped: dict[str, bytes] | None = None, finished: str | None = None,
            key: str | None = None) -> dict:
    """Run one job; returns its record (never raises for the job's own failure).

    Parameters
    ----------
    job : dict
        See the module docstring.
    shipped : dict input name -> bytes, optional
        The inputs' bytes (``--ship-inputs``: no shared filesystem). They are
        written to a private folder, the job runs there, and the outputs come
        back in the record's ``files`` (output name -> bytes) for the client
        to write.
    finished : str, optional
        Where to leave the record of a job that succeeded (a file of
        :data:`FINISHED_DIR`), written atomically after its outputs.
    key : str, optional
        The job's key (:func:`job_key`), for that record.

    Returns
    -------
    dict
        ``status`` ("ok" | "error"), ``error`` (one line or None), ``seconds``,
        ``worker``, and the metrics ``rde``, ``target_error``, ``foot_skate``.
    """
    t0 = time.perf_counter()
    record = {"status": "ok", "error": None, "worker": f"{socket.gethostname()}:{os.getpid()}",
              "rde": None, "target_error": None, "foot_skate": None}
    try:
        if shipped is None:
            record.update(RUNNERS[job["kind"]](job["inputs"], job["params"], job["outputs"]))
        else:
            record.update(_run_shipped(job, shipped, record))
    except Exception as e:  # bad input or a bug: this job's record, the others go on
        record.update(status="error", error=_one_line(e))
    record["seconds"] = time.perf_counter() - t0
    if finished is not None and record["status"] == "ok":
        from motionlap.toolkit.atomic import write_text_atomic
        from motionlap.toolkit.jsonio import dumps

        write_text_atomic(finished, dumps(job_record(job, key, record)))
    return record


def _run_shipped(job: dict, shipped: dict[str, bytes], record: dict) -> dict:
    """Run ``job`` in a private folder on the worker; its outputs go back as bytes."""
    with tempfile.TemporaryDirectory(prefix="motionlap-job-") as tmp:
        inputs = {}
        for name, path in job["inputs"].items():
            local = os.path.join(tmp, "in", name, os.path.basename(path))
            os.makedirs(os.path.dirname(local), exist_ok=True)
            with open(local, "wb") as fh:
                fh.write(shipped[name])
            inputs[name] = local
        outputs = {name: os.path.join(tmp, "out", name, os.path.basename(path))
                   for name, path in job["outputs"].items()}
        for path in outputs.values():
            os.makedirs(os.path.dirname(path), exist_ok=True)
        try:
            metrics = RUNNERS[job["kind"]](inputs, job["params"], outputs)
        except MotionlapError as e:  # name the user's files, not the worker's copies
            text = e.format()
            for local, original in [(inputs[k], job["inputs"][k]) for k in inputs] + \
                    [(outputs[k], job["outputs"][k]) for k in outputs]:
                text = text.replace(local, original)
            raise MotionlapError(text) from None
        record["files"] = {name: Path(path).read_bytes() for name, path in outputs.items()}
    return metrics
