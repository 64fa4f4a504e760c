"""``motionlap bench --batch``: the throughput of ``motionlap batch`` on one and two workers.

The same retargeting jobs (the short CMU clips onto the MakeHuman child and
adult when ../shared has them, else copies of the bundled walk onto its own
character) run on a local cluster of 1 and of 2 worker processes; the wall
time includes starting the cluster, as a user meets it.
"""
from __future__ import annotations

import os
import shutil
import tempfile
import time
from pathlib import Path

from motionlap.toolkit.bench import BenchSection
from motionlap.toolkit.paths import BUNDLED_CLIP, DATA_DIR, shared_dir

from .jobs import retarget_job

SHORT_CLIPS = ("cmu_02_01_walk.bvh", "cmu_02_03_run_jog.bvh", "cmu_49_05_run_leap.bvh",
               "cmu_12_03_walk.bvh")
TARGETS = ("mh_child_skeleton.json", "mh_adult_male_skeleton.json")
TARGET_SPEEDUP = 1.5


def bench_jobs(tmp: str) -> tuple[list[tuple[str, str, float]], str]:
    """(clip, target, scale) of every job, and where they come from."""
    mocap, meshes = shared_dir() / "mocap", shared_dir() / "meshes"
    if all((mocap / c).is_file() for c in SHORT_CLIPS) and \
            all((meshes / t).is_file() for t in TARGETS):
        return [(os.fspath(mocap / c), os.fspath(meshes / t), 0.056444)
                for t in TARGETS for c in SHORT_CLIPS], "CMU clips onto the MakeHuman child, adult"
    target = os.fspath(DATA_DIR / "walk_character_skeleton.json")
    copies = []
    for i in range(8):
        copies.append(os.path.join(tmp, f"walk{i}.bvh"))
        shutil.copyfile(BUNDLED_CLIP, copies[-1])
    return [(c, target, 1.0) for c in copies], "the bundled walk onto its character"


def bench_batch(quick: bool, clip: Path, log) -> dict:
    """Wall time and throughput of the same jobs on 1 and 2 local workers."""
    from .runner import run_batch

    out: dict = {"workers": {}}
    with tempfile.TemporaryDirectory(prefix="motionlap-bench-batch-") as tmp:
        specs, out["jobs_from"] = bench_jobs(tmp)
        out["jobs"] = len(specs)
        for workers in (1, 2):
            log(f"  batch: {len(specs)} jobs on {workers} worker(s)")
            folder = os.path.join(tmp, f"out{workers}")
            jobs = [retarget_job(c, t, folder, s) for c, t, s in specs]
            t0 = time.perf_counter()
            summary = run_batch(jobs, folder, workers=workers, force=True, quiet=True)
            wall = time.perf_counter() - t0
            busy = sum(r["seconds"] for r in summary["jobs"])
            s = summary["summary"]
            out["workers"][str(workers)] = {
                "wall_s": wall, "cluster_start_s": s["cluster_start_s"], "jobs_s": s["jobs_s"],
                "jobs_per_s": len(jobs) / s["jobs_s"], "job_s_mean": busy / len(jobs),
                "failed": s["failed"]}
    one, two = out["workers"]["1"], out["workers"]["2"]
    # throughput: jobs per second once the cluster is up (its start is reported beside)
    out["speedup_2_over_1"] = two["jobs_per_s"] / one["jobs_per_s"]
    out["speedup_2_over_1_wall"] = one["wall_s"] / two["wall_s"]
    out["targets"] = {"speedup_2_over_1": TARGET_SPEEDUP}
    out["targets_met"] = {"speedup_2_over_1": bool(out["speedup_2_over_1"] >= TARGET_SPEEDUP)}
    return out


SECTION = BenchSection("batch", "also time `motionlap batch` on 1 and 2 local workers "
                       "(extra [batch])", bench_batch)
