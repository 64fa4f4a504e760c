"""``motionlap batch``: many clips, targets or edits at once (see :mod:`motionlap.batch.runner`).

::

    motionlap batch retarget CLIPS... --to T1 [--to T2 ...] --out DIR [--scale S] [--mesh M ...]
    motionlap batch edit CLIPS... --edits E.json --out DIR
    motionlap batch JOBS.json --out DIR

JOBS.json is ``{"jobs": [{"edit": {"clip", "edits", "scale"?}}, {"retarget":
{"clip", "to", "mesh"?, "method"?, "scale"?}}, {"skin": {"mesh", "skeleton",
"motion", "method"?}}, {"render": {"clip", "edits"?, "format"?: "png" | "mp4"}},
{"mirror": {"clip"}}, {"retime": {"clip", "speed" | "duration"}}, {"loop": {"clip",
"frames": "A:B", "search"?}}, {"stitch": {"clips": [...], "blend"?, "keep_frames"?}},
{"path": {"clip", "path"}}]}`` (:data:`JOB_KEYS`), paths relative to the file.
Exit status 1 when a job failed, 0 otherwise.
"""
from __future__ import annotations

import json
import math
import os

from motionlap.toolkit.errors import MotionlapError
from motionlap.toolkit.inputs import ALLOW_OUTSIDE_ENV
from motionlap.toolkit.skeleton import UP_AXES

from . import jobs as J

PATH_KEYS = ("clip", "edits", "to", "mesh", "skeleton", "motion", "path")


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


#: What each job field must be (checked before any job is planned), and the words for it.
JOB_FIELDS = {
    **{k: (lambda v: isinstance(v, str) and v != "", "a file path (a string)") for k in PATH_KEYS},
    "scale": (lambda v: _number(v) and v > 0, "a positive number"),
    "up": (lambda v: v in UP_AXES, f"one of {sorted(UP_AXES)}"),
    "method": (lambda v: isinstance(v, str), "a skinning method's name"),
    "format": (lambda v: v in ("png", "mp4"), '"png" or "mp4"'),
    "width": (lambda v: isinstance(v, int) and not isinstance(v, bool), "a whole number"),
    "height": (lambda v: isinstance(v, int) and not isinstance(v, bool), "a whole number"),
    "clips": (lambda v: isinstance(v, list) and len(v) >= 2 and
              all(isinstance(c, str) and c != "" for c in v), "a list of two file paths or more"),
    **{k: (lambda v: _number(v) and v > 0, "a positive number")
       for k in ("speed", "duration", "blend")},
    "frames": (lambda v: isinstance(v, str) and v != "", 'frames "A:B" (a string)'),
    **{k: (lambda v: isinstance(v, bool), "true or false") for k in ("search", "keep_frames")},
}
JOB_KEYS = {"edit": ({"clip", "edits"}, {"scale", "up"}),
            "retarget": ({"clip", "to"}, {"scale", "mesh", "method", "up"}),
            "skin": ({"mesh", "skeleton", "motion"}, {"method"}),
            "render": ({"clip"}, {"edits", "format", "width", "height", "scale"}),
            "mirror": ({"clip"}, {"scale", "up"}),
            "retime": ({"clip"}, {"speed", "duration", "scale"}),
            "loop": ({"clip", "frames"}, {"search", "scale", "up"}),
            "stitch": ({"clips"}, {"blend", "keep_frames", "scale", "up"}),
            "path": ({"clip", "path"}, {"scale", "up"})}


def plan_retarget(clips: list[str], targets: list[str], out: str, scale: float,
                  meshes: list[str], method: str, up: str) -> list[dict]:
    """One job per (target, clip); ``meshes[i]`` is the mesh of ``targets[i]``."""
    if not targets:
        raise MotionlapError("batch retarget: give at least one --to TARGET")
    if meshes and len(meshes) != len(targets):
        raise MotionlapError(f"batch retarget: give one --mesh per --to ({len(targets)}), "
                             f"found {len(meshes)}")
    return [J.retarget_job(c, t, out, scale, meshes[i] if meshes else None, method, up)
            for i, t in enumerate(targets) for c in clips]


def read_jobs_file(path: str, out: str) -> list[dict]:
    """The jobs of a JOBS.json (errors name the file and the line of the job)."""
    from motionlap.toolkit.jsonio import read_json_document

    doc = read_json_document(path, "a JOBS.json")
    if not isinstance(doc, dict) or not isinstance(doc.get("jobs"), list):
        raise MotionlapError('expected {"jobs": [...]}', path)
    base = os.path.dirname(os.path.abspath(path))
    return [_job_from_json(entry, path, base, out) for entry in doc["jobs"]]


def _job_from_json(entry, path: str, base: str, out: str) -> dict:
    line = getattr(entry, "line", None)
    if not isinstance(entry, dict) or len(entry) != 1 or next(iter(entry)) not in JOB_KEYS:
        raise MotionlapError(f"expected a job {{KIND: {{...}}}} with KIND one of "
                             f"{sorted(JOB_KEYS)}", path, line)
    kind, spec = next(iter(entry.items()))
    required, optional = JOB_KEYS[kind]
    if not isinstance(spec, dict) or not required <= set(spec) or \
            set(spec) - required - optional:
        raise MotionlapError(f"{kind}: expected the keys {sorted(required)} and optionally "
                             f"{sorted(optional)}", path, getattr(spec, "line", line))
    for key, value in spec.items():
        ok, expected = JOB_FIELDS[key]
        if not ok(value):
            raise MotionlapError(f"{kind}.{key}: expected {expected}, found "
                                 f"{json.dumps(value)[:40]}", path, getattr(spec, "line", line))
    p = {k: (os.path.join(base, v) if k in PATH_KEYS else
             [os.path.join(base, c) for c in v] if k == "clips" else v) for k, v in spec.items()}
    if os.environ.get(ALLOW_OUTSIDE_ENV) != "1":
        folder = os.path.realpath(base)
        named = [(k, spec[k], p[k]) for k in PATH_KEYS if k in p] + \
            [("clips", c, full) for c, full in zip(spec.get("clips", []), p.get("clips", []))]
        for k, given_path, full in named:
            if os.path.commonpath([folder, os.path.realpath(full)]) != folder:
                raise MotionlapError(f"{kind}.{k}: {given_path!r} is outside the job file's "
                                     f"folder ({folder}): expected a file beside it or below "
                                     "(motionlap --allow-outside-files reads it anyway)",
                                     path, getattr(spec, "line", line))
    if kind in J.CLIP_EDITS:
        if kind == "retime" and ("speed" in spec) == ("duration" in spec):
            raise MotionlapError("retime: expected one of the keys 'speed' and 'duration'",
                                 path, getattr(spec, "line", line))
        params = {k: v for k, v in p.items() if k not in PATH_KEYS and k != "clips"}
        return J.clip_edit_job(kind, p["clips"] if kind == "stitch" else [p["clip"]], out,
                               params, p.get("path"))
    given = {k: v for k, v in p.items() if k in optional}   # the jobs' own defaults otherwise
    if kind == "edit":
        return J.edit_job(p["clip"], p["edits"], out, **given)
    if kind == "retarget":
        return J.retarget_job(p["clip"], p["to"], out, **given)
    if kind == "skin":
        return J.skin_job(p["mesh"], p["skeleton"], p["motion"], out, **given)
    renamed = {"fmt" if k == "format" else k: v for k, v in given.items()}
    return J.render_job(p["clip"], out, **renamed)


def plan(args) -> list[dict]:
    """The jobs the command line asks for."""
    if args.mode == "retarget":
        return plan_retarget(args.clips, args.to or [], args.out, args.scale, args.mesh or [],
                             args.method, args.up)
    if args.mode == "edit":
        if not args.edits:
            raise MotionlapError("batch edit: give --edits EDITS.json")
        return [J.edit_job(c, args.edits, args.out, args.scale, args.up) for c in args.clips]
    if args.mode.lower().endswith(".json"):
        if args.clips:
            raise MotionlapError(f"batch {args.mode}: a jobs file takes no clips on the "
                                 "command line")
        return read_jobs_file(args.mode, args.out)
    raise MotionlapError(f"batch: expected 'retarget', 'edit' or a JOBS.json, "
                         f"found {args.mode!r}")


def cmd_batch(args) -> int:
    from .runner import format_table, run_batch

    if args.workers is not None and args.workers < 1:
        raise MotionlapError(f"--workers: expected a number >= 1, found {args.workers}")
    jobs = plan(args)
    if not jobs:
        raise MotionlapError(f"batch {args.mode}: no jobs (give clips)")
    summary = run_batch(jobs, args.out, args.workers, args.scheduler, args.ship_inputs,
                        args.force, args.quiet)
    print(format_table(summary))
    print(f"wrote {os.path.join(args.out, 'batch.json')}")
    return 1 if summary["summary"]["failed"] else 0


def register(sub) -> None:
    """Add ``batch`` to the root parser (entry point ``motionlap.commands``)."""
    q = sub.add_parser("batch", help="a whole library at once (retarget, edit, or a JOBS.json) "
                                     "on a Dask cluster, local by default")
    q.add_argument("mode", metavar="retarget|edit|JOBS.json")
    q.add_argument("clips", nargs="*", help="clips (BVH, AMC, CLIP.glb#NAME)")
    q.add_argument("--to", action="append",
                   help="retarget: a target (SKELETON.json, BVH, or a rigged .glb/.gltf/.vrm "
                        "character: its .glb with the clip is written too); repeat for several")
    q.add_argument("--mesh", action="append", help="retarget: the mesh of each --to, in order "
                                                   "(writes .glb beside the .bvh)")
    q.add_argument("--method", choices=["bbw", "biharmonic", "laplacian"], default="bbw",
                   help="retarget --mesh: skinning method (default bbw)")
    q.add_argument("--edits", help="edit: the EDITS.json applied to every clip")
    q.add_argument("--out", required=True, help="output folder: OUT/<target>/<clip>.bvh, "
                                                "OUT/batch.json")
    q.add_argument("--scale", type=float, default=1.0,
                   help="multiply lengths on reading (retarget: source to target units)")
    q.add_argument("--up", default="+Y")
    q.add_argument("--workers", type=int, help="local worker processes (default: the cores)")
    q.add_argument("--scheduler", help="tcp://HOST:PORT of a running Dask scheduler instead")
    q.add_argument("--ship-inputs", action="store_true",
                   help="send the input files with the jobs and bring the outputs back "
                        "(workers without this filesystem)")
    q.add_argument("--force", action="store_true", help="redo every job, done before or not")
    q.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    q.set_defaults(func=cmd_batch)
