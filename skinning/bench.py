"""Skinning benchmark on the MakeHuman adult (13,380 vertices): the issue's speed targets.

``run_skin_bench(quick)`` binds the adult body with every method twice (fresh
into an empty temporary cache, then cached), times one deformed frame
(single-frame call, median) and a batch of frames (per frame), and, for the
laplacian method, the factorization. ``quick`` skips the bbw fresh bind (the
slow one, ~15 s) and uses the 6k body for it.
"""
from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from toolkit.bench import BenchSection
from toolkit.errors import MotionlapError
from toolkit.paths import SHARED_ENV, shared_dir

TARGETS = {"bbw_bind_s": 30.0, "biharmonic_bind_s": 10.0, "deform_frame_ms": 2.0,
           "cached_bind_s": 1.0, "laplacian_factor_s": 10.0, "laplacian_frame_ms": 50.0}


def _meshes_dir() -> Path:
    path = shared_dir() / "meshes"
    if not (path / "mh_adult_male.obj").is_file():
        raise MotionlapError("the MakeHuman meshes are needed for the skinning bench "
                             f"({SHARED_ENV} sets the shared folder)", str(path))
    return path


def _median_ms(fn, repeats: int) -> float:
    fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return float(np.median(times) * 1000)


def run_skin_bench(quick: bool = False, progress: bool = True) -> dict:
    """Measure binding and deformation; returns a JSON-ready dict.

    Keys per method: ``bind_s`` (fresh), ``bind_cached_s``, ``frame_ms``
    (one frame alone), ``batch_frame_ms`` (per frame over a 60-frame call),
    ``tet_vertices``; laplacian also ``factor_s``; and ``targets`` with
    ``met`` flags.
    """
    from .bind import METHODS, bind
    from .mesh_io import load_mesh
    from .poses import posed_motion, standard_poses
    from toolkit.skeleton_json import read_skeleton_json

    meshes = _meshes_dir()
    V, F = load_mesh(meshes / "mh_adult_male.obj")
    skeleton, _ = read_skeleton_json(meshes / "mh_adult_male_skeleton.json")
    poses = standard_poses(skeleton)
    frames = np.concatenate([posed_motion(skeleton, p).positions() for p in poses.values()])
    batch = np.repeat(frames, 15, axis=0)                      # 60 frames
    out = {"vertices": int(len(V)), "faces": int(len(F)), "quick": bool(quick), "methods": {}}
    with tempfile.TemporaryDirectory(prefix="motionlap-skin-bench-") as cache:
        for method in METHODS:
            if progress:
                print(f"skin bench: {method}...", flush=True, file=sys.stderr)
            Vm, Fm = V, F
            if quick and method == "bbw":
                Vm, Fm = load_mesh(meshes / "mh_adult_male_6k.obj")
            t = time.perf_counter()
            b = bind(Vm, Fm, skeleton, method, cache_dir=cache, quiet=True)
            fresh = time.perf_counter() - t
            t = time.perf_counter()
            again = bind(Vm, Fm, skeleton, method, cache_dir=cache, quiet=True)
            cached = time.perf_counter() - t
            assert again.timings.get("cached")
            frame = frames[1]
            r = {"mesh_vertices": int(len(Vm)), "bind_s": round(fresh, 3),
                 "bind_cached_s": round(cached, 3),
                 "stages_s": {k: round(v, 3) for k, v in b.timings.items()
                              if isinstance(v, float)},
                 "frame_ms": round(_median_ms(lambda: again.deform(frame, skeleton), 20), 3)}
            t = time.perf_counter()
            again.deform(batch, skeleton)
            r["batch_frame_ms"] = round((time.perf_counter() - t) / len(batch) * 1000, 3)
            if method == "laplacian":
                r["factor_s"] = round(b.timings["factor_s"], 3)
            out["methods"][method] = r
    m = out["methods"]
    checks = {
        "bbw_bind_s": (m["bbw"]["bind_s"], TARGETS["bbw_bind_s"]),
        "biharmonic_bind_s": (m["biharmonic"]["bind_s"], TARGETS["biharmonic_bind_s"]),
        "cached_bind_s": (max(v["bind_cached_s"] for v in m.values()), TARGETS["cached_bind_s"]),
        "deform_frame_ms_bbw": (m["bbw"]["frame_ms"], TARGETS["deform_frame_ms"]),
        "deform_frame_ms_biharmonic": (m["biharmonic"]["frame_ms"], TARGETS["deform_frame_ms"]),
        "laplacian_factor_s": (m["laplacian"]["factor_s"], TARGETS["laplacian_factor_s"]),
        "laplacian_frame_ms": (m["laplacian"]["frame_ms"], TARGETS["laplacian_frame_ms"]),
    }
    out["targets"] = {k: {"value": v, "target": t, "met": bool(v <= t)}
                      for k, (v, t) in checks.items()}
    return out


SECTION = BenchSection("skinning", "also time binding and deformation on the MakeHuman adult "
                       "(skinning extra)", lambda quick, clip, log: run_skin_bench(quick))


if __name__ == "__main__":  # python -m skinning.bench [--quick]
    import json
    print(json.dumps(run_skin_bench("--quick" in sys.argv), indent=1))
