"""Skinning benchmark on the MakeHuman adult (13,380 vertices): speed and accuracy.

``run_skin_bench(quick)`` binds the adult body with every method twice (fresh
into an empty temporary cache, then cached), times one deformed frame
(single-frame call, median) and a batch of frames (per frame), and, for the
laplacian method, the factorization. ``quick`` skips the bbw fresh bind (the
slow one, ~15 s) and uses the 6k body for it.

Accuracy: the combined random poses (:func:`combined_random_poses`: every
shoulder, elbow, hip, knee and spine joint rotated at once, 60 degrees about a
random axis, 20 poses, seed 0) against linear blend skinning with MakeHuman's
artist weights, from the posed joint positions alone and with the poses'
own rotations as the twist source; mean and max vertex distance in cm. Only
on the full-resolution body (the artist weights are per vertex of it), so
``quick`` has no bbw accuracy.
"""
from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from motionlap.toolkit.bench import BenchSection
from motionlap.toolkit.errors import MotionlapError
from motionlap.toolkit.paths import SHARED_ENV, shared_dir

TARGETS = {"bbw_bind_s": 30.0, "biharmonic_bind_s": 10.0, "deform_frame_ms": 2.0,
           "cached_bind_s": 1.0, "laplacian_factor_s": 10.0, "laplacian_frame_ms": 50.0,
           "combined60_mean_cm": 1.5}

#: The joints the combined random poses rotate: shoulders (collarbone and
#: upper arm), elbows, hips, knees and the three spine joints.
COMBINED_JOINTS = ("LeftShoulder", "RightShoulder", "LeftArm", "RightArm", "LeftForeArm",
                   "RightForeArm", "LeftUpLeg", "RightUpLeg", "LeftLeg", "RightLeg",
                   "LowerBack", "Spine", "Spine1")
#: The combined pose sets of the bench: name -> keyword arguments of
#: :func:`combined_random_poses`.
COMBINED_SETS = {"combined60": {"count": 20, "degrees": 60.0, "seed": 0, "exact": True},
                 "combined_upto60": {"count": 20, "degrees": 60.0, "seed": 0, "exact": False}}


def _meshes_dir() -> Path:
    path = shared_dir() / "meshes"
    if not (path / "mh_adult_male.obj").is_file():
        raise MotionlapError("the MakeHuman meshes are needed for the skinning bench "
                             f"({SHARED_ENV} sets the shared folder)", str(path))
    return path


def combined_random_poses(skeleton, count: int = 20, degrees: float = 60.0, seed: int = 0,
                          exact: bool = True, joints=COMBINED_JOINTS):
    """Random poses rotating many joints at once: a ``count``-frame Motion.

    Every joint of ``joints`` gets a local rotation about a uniformly random
    axis (the rest frame; the rest pose has identity rotations) by
    ``degrees`` (``exact``) or by an angle uniform in [-degrees, degrees];
    the root stays at rest. The rotations include twist about the bones,
    which joint positions cannot show.

    Parameters
    ----------
    skeleton : Skeleton
        Must have every name of ``joints``.
    count : int
    degrees : float
    seed : int
        Of ``numpy.random.default_rng``: the same seed gives the same poses.
    exact : bool
    joints : sequence of str

    Returns
    -------
    Motion
        Local rotations (count, J, 3, 3); ``positions()`` is (count, J, 3).
    """
    from motionlap.toolkit.rotations import axis_angle_to_matrix
    from motionlap.toolkit.skeleton_json import rest_motion

    rng = np.random.default_rng(seed)
    motion = rest_motion(skeleton, count)
    index = [skeleton.index(name) for name in joints]
    for f in range(count):
        for j in index:
            axis = rng.normal(size=3)
            angle = degrees if exact else rng.uniform(-degrees, degrees)
            motion.rotations[f, j] = axis_angle_to_matrix(axis / np.linalg.norm(axis), angle)
    return motion


def _angle_text(degrees: float, exact: bool, **_) -> str:
    """How :func:`combined_random_poses` draws the angle, for the bench JSON."""
    return f"{degrees:g} degrees" if exact else f"uniform in [-{degrees:g}, {degrees:g}] degrees"


def artist_reference(V: np.ndarray, W: np.ndarray, motion, chunk: int = 5) -> np.ndarray:
    """:func:`motionlap.skinning.poses.artist_lbs` a few frames at a time: (F, n, 3) float.

    It holds every joint's transform of every vertex at once, (F, J, n, 3):
    for 20 frames of the 13k body 250 MB, against 60 MB in chunks of 5.

    Parameters
    ----------
    V : (n, 3) float
    W : (n, J) float
        Artist weights (:func:`motionlap.skinning.poses.load_artist_weights`).
    motion : Motion
    chunk : int
    """
    from .poses import artist_lbs
    return np.concatenate([artist_lbs(V, W, motion.slice(f, min(f + chunk, motion.num_frames)))
                           for f in range(0, motion.num_frames, chunk)])


def pose_errors(binding, skeleton, motion, reference: np.ndarray) -> dict:
    """Mean and max vertex distance (cm) of a binding's deformation to ``reference``.

    Parameters
    ----------
    binding : motionlap.skinning.bind.Binding
    skeleton : Skeleton
    motion : Motion
        The poses; ``binding`` sees their joint positions, and for the
        ``twist_known`` entries their rotations as the twist source too.
    reference : (F, n, 3) float

    Returns
    -------
    dict
        ``mean_cm``, ``max_cm``, ``worst_pose_mean_cm`` (positions alone) and
        ``twist_known_mean_cm``.
    """
    P = motion.positions()
    d = np.linalg.norm(binding.deform(P, skeleton) - reference, axis=2)
    dt = np.linalg.norm(binding.deform(P, skeleton, twist_source=motion) - reference, axis=2)
    return {"mean_cm": round(float(d.mean()) * 100, 3),
            "max_cm": round(float(d.max()) * 100, 2),
            "worst_pose_mean_cm": round(float(d.mean(axis=1).max()) * 100, 3),
            "twist_known_mean_cm": round(float(dt.mean()) * 100, 3)}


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
    ``stages_s``; laplacian also ``factor_s``; one entry per pose set of
    :data:`COMBINED_SETS` (:func:`pose_errors`, cm; absent for the 6k body
    of ``quick``); ``combined_poses`` says how those were made; and
    ``targets`` with ``met`` flags.
    """
    from .bind import METHODS, bind
    from .mesh_io import load_mesh
    from .poses import load_artist_weights, posed_motion, standard_poses
    from motionlap.toolkit.skeleton_json import read_skeleton_json

    meshes = _meshes_dir()
    V, F = load_mesh(meshes / "mh_adult_male.obj")
    skeleton, _ = read_skeleton_json(meshes / "mh_adult_male_skeleton.json")
    poses = standard_poses(skeleton)
    frames = np.concatenate([posed_motion(skeleton, p).positions() for p in poses.values()])
    batch = np.repeat(frames, 15, axis=0)                      # 60 frames
    combined, references = {}, {}
    weights_file = meshes / "mh_cmu_mb_skin_weights.json"
    if weights_file.is_file():      # an optional extra of the shared meshes
        W_artist = load_artist_weights(weights_file, skeleton, len(V))
        for name, kw in COMBINED_SETS.items():
            combined[name] = combined_random_poses(skeleton, **kw)
            references[name] = artist_reference(V, W_artist, combined[name])
    out = {"vertices": int(len(V)), "faces": int(len(F)), "quick": bool(quick),
           "combined_poses": {
               "sets": {name: dict(kw, axis="uniformly random", angle=_angle_text(**kw))
                        for name, kw in COMBINED_SETS.items()},
               "joints": list(COMBINED_JOINTS),
               "reference": "LBS with MakeHuman's artist weights under the same local rotations"
                            if combined else f"skipped: no {weights_file}",
               "unit": "cm; mean and max over all poses and vertices of the vertex distance"},
           "methods": {}}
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
            if len(Vm) == len(V):
                for name, motion in combined.items():
                    r[name] = pose_errors(again, skeleton, motion, references[name])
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
    for method, r in m.items():
        if "combined60" in r:
            checks[f"combined60_mean_cm_{method}"] = (r["combined60"]["mean_cm"],
                                                      TARGETS["combined60_mean_cm"])
    out["targets"] = {k: {"value": v, "target": t, "met": bool(v <= t)}
                      for k, (v, t) in checks.items()}
    return out


SECTION = BenchSection("skinning", "also time binding and deformation on the MakeHuman adult "
                       "(skinning extra)", lambda quick, clip, log: run_skin_bench(quick))


if __name__ == "__main__":  # python -m motionlap.skinning.bench [--quick]
    import json
    print(json.dumps(run_skin_bench("--quick" in sys.argv), indent=1))
