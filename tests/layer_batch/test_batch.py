"""``motionlap batch``: a library onto two characters, failures isolated, resumable, a real
Dask scheduler with a worker killed mid-run, inputs shipped to workers without our files."""
from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from helpers import require_extra

require_extra("distributed", "batch")

from motionlap.toolkit.bvh import read_bvh  # noqa: E402
from motionlap.toolkit.cli import main  # noqa: E402
from motionlap.toolkit.metrics import relative_distance_error  # noqa: E402
from motionlap.toolkit.skeleton_json import read_skeleton_json  # noqa: E402

CMU_TO_M = "0.056444"
TARGETS = ("mh_child_skeleton.json", "mh_adult_male_skeleton.json")
QUICK_CLIPS = ("cmu_02_01_walk.bvh", "cmu_02_03_run_jog.bvh", "cmu_49_05_run_leap.bvh",
               "cmu_12_03_walk.bvh")


def cmu_unit_clips(mocap_dir: Path) -> list[Path]:
    """The shared CMU clips in CMU units (the ``_scaled_m`` ones are in metres)."""
    clips = sorted(p for p in mocap_dir.glob("cmu_*.bvh") if "scaled_m" not in p.name)
    assert len(clips) >= 10, clips
    return clips


def truncated_copy(clip: Path, folder: Path) -> Path:
    out = folder / "truncated_walk.bvh"
    data = clip.read_bytes()
    out.write_bytes(data[: len(data) // 3])
    return out


def check_output(path: Path, source: Path, target) -> None:
    """A retargeted clip that reads back, with the source's frames and the target's bones."""
    m = read_bvh(path)
    assert m.num_frames == read_bvh(source).num_frames
    assert m.skeleton.names == target.names
    assert relative_distance_error(m.positions(), target) < 1e-4


def batch_args(clips, meshes_dir, out, *extra):
    return ["batch", "retarget", *map(str, clips),
            *[a for t in TARGETS for a in ("--to", str(meshes_dir / t))],
            "--scale", CMU_TO_M, "--out", str(out), "-q", *extra]


@pytest.mark.slow
def test_library_onto_two_characters_isolates_the_bad_file_and_resumes(
        mocap_dir, meshes_dir, tmp_path, capsys):
    clips = cmu_unit_clips(mocap_dir) + [truncated_copy(mocap_dir / QUICK_CLIPS[0], tmp_path)]
    out = tmp_path / "out"
    t0 = time.perf_counter()
    assert main(batch_args(clips, meshes_dir, out, "--workers", "2")) == 1
    first = time.perf_counter() - t0
    summary = json.loads((out / "batch.json").read_text())
    records = {r["id"]: r for r in summary["jobs"]}
    assert len(records) == len(summary["jobs"]) == 2 * len(clips)     # one record per job
    for t in TARGETS:
        target = read_skeleton_json(meshes_dir / t)[0]
        for clip in clips:
            r = records[f"retarget:{Path(t).stem}/{clip.stem}"]
            bvh = out / Path(t).stem / f"{clip.stem}.bvh"
            if clip.name == "truncated_walk.bvh":
                assert r["status"] == "error" and "truncated_walk.bvh:" in r["error"]
                assert "\n" not in r["error"] and not bvh.exists() and r["outputs"] == {}
            else:
                assert r["status"] == "ok", r
                assert r["rde"] < 1e-4 and r["foot_skate"] >= 0 and r["seconds"] > 0
                check_output(bvh, clip, target)
    assert not [p for p in out.rglob(".*")]                          # no temporaries left
    table = capsys.readouterr().out
    assert "2 failed" in table and "truncated_walk.bvh:" in table
    # the same command again: every job is known, nothing runs
    stamps = {p: p.stat().st_mtime_ns for p in out.rglob("*.bvh")}
    t0 = time.perf_counter()
    assert main(batch_args(clips, meshes_dir, out)) == 1
    again = time.perf_counter() - t0
    assert again < 0.15 * first, (again, first)
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*.bvh")} == stamps
    resumed = json.loads((out / "batch.json").read_text())["summary"]
    assert resumed["cached"] == 2 * len(clips) and resumed["failed"] == 2


def test_changed_input_is_redone_and_force_redoes_all(bundled_walk, tmp_path):
    edits = tmp_path / "lift.json"
    edits.write_text(json.dumps({"frames": [0, 359], "constraints": [
        {"frames": [0, 0], "fixed": True},
        {"joint": "RightFoot", "frame": 180, "offset": [0.0, 2.0, 0.0]}]}))
    clips = []
    for name in ("a", "b"):
        clips.append(tmp_path / f"{name}.bvh")
        clips[-1].write_bytes(bundled_walk.read_bytes())
    out = tmp_path / "out"
    args = ["batch", "edit", *map(str, clips), "--edits", str(edits), "--out", str(out), "-q",
            "--workers", "1"]
    assert main(args) == 0
    first = json.loads((out / "batch.json").read_text())
    assert [r["status"] for r in first["jobs"]] == ["ok", "ok"]
    edited = read_bvh(out / "lift" / "a.bvh")
    foot = edited.skeleton.index("RightFoot")
    lift = edited.positions()[180, foot] - read_bvh(bundled_walk).positions()[180, foot]
    assert abs(lift[1] - 2.0) < 0.05 and first["jobs"][0]["target_error"] < 0.05
    text = clips[1].read_text().replace("Frame Time: 0.008333", "Frame Time: 0.01", 1)
    assert text != clips[1].read_text()
    clips[1].write_text(text)                                          # b changes, a does not
    assert main(args) == 0
    second = {r["id"]: r for r in json.loads((out / "batch.json").read_text())["jobs"]}
    assert second["edit:lift/a"].get("cached") and not second["edit:lift/b"].get("cached")
    assert main(args + ["--force"]) == 0
    third = json.loads((out / "batch.json").read_text())["jobs"]
    assert not any(r.get("cached") for r in third)


def test_a_job_finished_after_the_last_summary_is_not_redone(bundled_walk, tmp_path):
    # Ctrl+C while workers finish: their records are in OUT/batch.finished, not in batch.json
    edits = tmp_path / "pin.json"
    edits.write_text(json.dumps({"constraints": [{"frames": [0, 0], "fixed": True}]}))
    clips = []
    for name in ("a", "b"):
        clips.append(tmp_path / f"{name}.bvh")
        clips[-1].write_bytes(bundled_walk.read_bytes())
    out = tmp_path / "out"
    args = ["batch", "edit", *map(str, clips), "--edits", str(edits), "--out", str(out), "-q",
            "--workers", "1"]
    assert main(args) == 0
    stamps = {p: p.stat().st_mtime_ns for p in out.rglob("*.bvh")}
    assert len(stamps) == 2
    # as if stopped before the summary was written: the records the workers left are there
    summary = json.loads((out / "batch.json").read_text())["jobs"]
    (out / "batch.json").unlink()
    (out / "batch.finished").mkdir()
    for r in summary:
        (out / "batch.finished" / f"{r['key']}.json").write_text(json.dumps(r))
    assert main(args) == 0
    again = json.loads((out / "batch.json").read_text())["jobs"]
    assert all(r.get("cached") for r in again), again
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*.bvh")} == stamps
    assert not (out / "batch.finished").exists()        # all in the summary again
    # and a worker leaves that record as soon as its job has succeeded
    from motionlap.batch.jobs import edit_job, job_key, run_job

    job = edit_job(str(clips[0]), str(edits), str(tmp_path / "solo"))
    os.makedirs(os.path.dirname(job["outputs"]["bvh"]), exist_ok=True)
    left = tmp_path / "solo.json"
    assert run_job(job, None, str(left), job_key(job))["status"] == "ok"
    assert json.loads(left.read_text())["key"] == job_key(job)


def test_jobs_file_and_errors_before_any_work(bundled_walk, tmp_path, capsys):
    jobs = tmp_path / "jobs.json"
    edits = tmp_path / "pin.json"
    edits.write_text(json.dumps({"constraints": [{"frames": [0, 0], "fixed": True}]}))
    (tmp_path / "walk.bvh").write_bytes(bundled_walk.read_bytes())
    jobs.write_text(json.dumps({"jobs": [
        {"edit": {"clip": "walk.bvh", "edits": "pin.json"}},
        {"edit": {"clip": "missing.bvh", "edits": "pin.json"}}]}, indent=1))
    out = tmp_path / "out"
    assert main(["batch", str(jobs), "--out", str(out), "-q", "--workers", "1"]) == 1
    recs = json.loads((out / "batch.json").read_text())["jobs"]
    assert recs[0]["status"] == "ok" and (out / "pin" / "walk.bvh").is_file()
    assert recs[1]["status"] == "error" and "missing.bvh: no such file" in recs[1]["error"]
    capsys.readouterr()
    # a FIFO as a clip: its job's error, no wait (hashing it would block)
    fifo = tmp_path / "pipe.bvh"
    os.mkfifo(fifo)
    assert main(["batch", "edit", str(fifo), "--edits", str(edits), "--out",
                 str(tmp_path / "o3"), "-q", "--workers", "1"]) == 1
    (rec,) = json.loads((tmp_path / "o3" / "batch.json").read_text())["jobs"]
    assert "pipe.bvh: is a FIFO" in rec["error"]
    capsys.readouterr()
    # a job that is not one: the file and its line, exit 2, nothing written
    jobs.write_text('{"jobs": [\n  {"edit": {"clip": "a.bvh"}}\n]}')
    assert main(["batch", str(jobs), "--out", str(tmp_path / "o2")]) == 2
    assert f"{jobs}:2: edit: expected the keys" in capsys.readouterr().err
    assert not (tmp_path / "o2").exists()
    # fields of the wrong type: the job's line and the field, before any work
    for job, field in (({"edit": {"clip": 5, "edits": "pin.json"}}, "edit.clip"),
                       ({"edit": {"clip": None, "edits": "pin.json"}}, "edit.clip"),
                       ({"retarget": {"clip": "a.bvh", "to": {"a": 1}}}, "retarget.to"),
                       ({"edit": {"clip": "a.bvh", "edits": "e.json", "scale": "big"}},
                        "edit.scale"),
                       ({"edit": {"clip": "a.bvh", "edits": "e.json", "up": 5}}, "edit.up")):
        jobs.write_text('{"jobs": [\n' + json.dumps(job) + "\n]}")
        assert main(["batch", str(jobs), "--out", str(tmp_path / "o2")]) == 2
        err = capsys.readouterr().err
        assert f"{jobs}:2: {field}: expected" in err and err.count("\n") == 1, err
        assert not (tmp_path / "o2").exists()
    # a scheduler that is not an address: one line, no folder made
    assert main(["batch", "edit", str(bundled_walk), "--edits", str(edits), "--out",
                 str(tmp_path / "o4"), "--scheduler", "not a url"]) == 2
    assert "is not a scheduler address" in capsys.readouterr().err
    assert not (tmp_path / "o4").exists()
    # an output that is an input
    assert main(["batch", "edit", str(out / "pin" / "walk.bvh"), "--edits", str(edits),
                 "--out", str(out / "pin" / ".."), "-q"]) == 2
    assert "the output is an input" in capsys.readouterr().err


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _start(args, log: Path):
    return subprocess.Popen([sys.executable, "-m", *args], stdout=log.open("w"),
                            stderr=subprocess.STDOUT, start_new_session=True)


@pytest.fixture
def dask_cluster(tmp_path):
    """A real ``dask scheduler`` and two ``dask worker`` processes on 127.0.0.1 (no nanny:
    a killed worker stays dead)."""
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = [_start(["distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port",
                     str(port), "--no-dashboard"], tmp_path / "scheduler.log")]
    time.sleep(1.0)
    for i in range(2):
        procs.append(_start(["distributed.cli.dask_worker", address, "--nthreads", "1",
                             "--no-nanny", "--no-dashboard", "--name", f"w{i}"],
                            tmp_path / f"worker{i}.log"))
    from distributed import Client
    with Client(address, timeout="30s") as c:
        c.wait_for_workers(2, timeout=60)
    try:
        yield address, procs[1:]
    finally:
        for p in procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)


@pytest.mark.slow
@pytest.mark.parametrize("ship", [False, True], ids=["shared-files", "ship-inputs"])
def test_scheduler_with_a_worker_killed_mid_run(dask_cluster, mocap_dir, meshes_dir, tmp_path,
                                                ship):
    address, workers = dask_cluster
    clips = [mocap_dir / c for c in QUICK_CLIPS]
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "motionlap.toolkit.cli",
           *batch_args(clips, meshes_dir, out, "--scheduler", address),
           *(["--ship-inputs"] if ship else [])]
    run = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    summary = out / "batch.json"
    deadline = time.time() + 120
    while time.time() < deadline and run.poll() is None:     # the first job has finished
        if summary.exists() and json.loads(summary.read_text())["jobs"]:
            break
        time.sleep(0.1)
    done_at_kill = len(json.loads(summary.read_text())["jobs"]) if summary.exists() else 0
    os.killpg(workers[0].pid, signal.SIGKILL)
    stdout, stderr = run.communicate(timeout=300)
    assert run.returncode == 0, stderr[-2000:] + stdout[-2000:]
    assert workers[0].wait(timeout=10) != 0 and done_at_kill < 2 * len(clips)
    log = (tmp_path / "scheduler.log").read_text()
    assert "Remove worker" in log and "name: w0" in log          # it was lost mid-run
    records = json.loads(summary.read_text())["jobs"]
    ids = [r["id"] for r in records]
    assert len(ids) == len(set(ids)) == 2 * len(clips)              # complete, no duplicates
    for t in TARGETS:
        target = read_skeleton_json(meshes_dir / t)[0]
        for clip in clips:
            check_output(out / Path(t).stem / f"{clip.stem}.bvh", clip, target)
    assert sorted(p.name for p in out.rglob("*") if p.is_file()) == sorted(
        ["batch.json"] + [f"{c.stem}.bvh" for c in clips] * 2)          # nothing else written
    assert all(r["status"] == "ok" and np.isfinite(r["rde"]) for r in records)


def test_mixed_jobs_with_shipped_inputs(bundled_walk, tmp_path):
    """edit, skin and render jobs from a JOBS.json, the files sent with the jobs."""
    require_extra("igl", "skinning")
    require_extra("open3d", "viewer")
    from motionlap.toolkit.paths import DATA_DIR

    edits = tmp_path / "lift.json"
    edits.write_text(json.dumps({"constraints": [
        {"frames": [0, 0], "fixed": True},
        {"joint": "RightFoot", "frame": 180, "offset": [0.0, 2.0, 0.0]}]}))
    jobs = tmp_path / "jobs.json"
    jobs.write_text(json.dumps({"jobs": [
        {"edit": {"clip": str(bundled_walk), "edits": "lift.json"}},
        {"skin": {"mesh": str(DATA_DIR / "walk_character.obj"),
                  "skeleton": str(DATA_DIR / "walk_character_skeleton.json"),
                  "motion": str(bundled_walk), "method": "bbw"}},
        {"render": {"clip": str(bundled_walk), "edits": "lift.json", "width": 320,
                    "height": 200}}]}))
    out = tmp_path / "out"
    # the clips sit outside the job file's folder: refused, unless allowed
    assert main(["batch", str(jobs), "--out", str(out), "-q"]) == 2
    assert not out.exists()
    assert main(["--allow-outside-files", "batch", str(jobs), "--out", str(out),
                 "--ship-inputs", "-q", "--workers", "2"]) == 0
    records = {r["kind"]: r for r in json.loads((out / "batch.json").read_text())["jobs"]}
    assert all(r["status"] == "ok" for r in records.values()), records
    edited = read_bvh(out / "lift" / "walk.bvh")
    assert edited.num_frames == read_bvh(bundled_walk).num_frames
    glb = (out / "walk_character_skeleton" / "walk.glb").read_bytes()
    assert glb[:4] == b"glTF" and int.from_bytes(glb[8:12], "little") == len(glb)
    png = (out / "lift" / "walk.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    # the worker's private copies are not named anywhere in the records
    assert str(tmp_path) in json.dumps(records) and "motionlap-job-" not in json.dumps(records)


def test_a_character_target_writes_its_glb_beside_the_bvh(tmp_path):
    from motionlap.batch.jobs import retarget_job

    job = retarget_job("clips/walk.bvh", "chars/Robot.glb", str(tmp_path))
    assert job["outputs"] == {"bvh": str(tmp_path / "Robot" / "walk.bvh"),
                              "glb": str(tmp_path / "Robot" / "walk.glb")}
    job = retarget_job("clips/walk.bvh", "skel/child.json", str(tmp_path))
    assert set(job["outputs"]) == {"bvh"}


@pytest.mark.slow
def test_ctrl_c_stops_with_one_line_and_keeps_what_finished(mocap_dir, characters_dir,
                                                            tmp_path):
    """Ctrl+C reaches the whole process group (workers included): one line, exit 130, the
    jobs recorded before it kept in batch.json (a run again does not redo them)."""
    # enough jobs (2 per clip) that the batch is still running when the signal comes: with 8
    # it had finished by then now and again on a busy machine
    clips = [str(c) for c in sorted(cmu_unit_clips(mocap_dir), key=lambda c: c.stat().st_size)
             ][:8]
    targets = [characters_dir / "kaykit_manny" / "manny_med_mod.gltf",
               characters_dir / "cesium_man" / "CesiumMan.glb"]
    out = tmp_path / "out"
    argv = [sys.executable, "-m", "motionlap.toolkit.cli", "batch", "retarget", *clips,
            *[a for t in targets for a in ("--to", str(t))], "--out", str(out),
            "--scale", CMU_TO_M, "--workers", "2", "-q"]
    # Ctrl+C's default action in the batch, as at a terminal: a test run started in the
    # background (nohup, `cmd &`) inherits SIGINT ignored, and so would the batch
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    end = time.time() + 180
    # until a first job has finished: its record is in batch.finished/ at once (batch.json
    # may only be written at the end, when it is too late to interrupt)
    while time.time() < end and proc.poll() is None:
        if any((out / "batch.finished").glob("*.json")):
            break
        time.sleep(0.05)
    assert proc.poll() is None, "the batch ended before it could be interrupted"
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and err.strip().splitlines() == ["motionlap: interrupted"], err
    # what finished is kept: in batch.json when the client had collected it, else in the
    # records the workers left in batch.finished/ (the next run reads both)
    summary = out / "batch.json"
    records = json.loads(summary.read_text())["jobs"] if summary.is_file() else []
    records += [json.loads(f.read_text()) for f in (out / "batch.finished").glob("*.json")]
    done = list({j["id"]: j for j in records if j["status"] == "ok"}.values())
    assert done and len(done) < len(clips) * len(targets)
    again = subprocess.run(argv, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr
    cached = [j for j in json.loads((out / "batch.json").read_text())["jobs"]
              if j.get("cached")]
    assert {j["id"] for j in done} <= {j["id"] for j in cached}


def test_the_whole_clip_edits_as_jobs_make_what_their_commands_make(
        bundled_walk, tmp_path, capsys):
    (tmp_path / "walk.bvh").write_bytes(bundled_walk.read_bytes())
    walk = tmp_path / "walk.bvh"
    P = read_bvh(walk).positions()
    root = P[:, 0]
    (tmp_path / "arc.json").write_text(json.dumps({"points": [
        root[0].tolist(), (0.5 * (root[0] + root[-1]) + [3.0, 0.0, 0.0]).tolist(),
        root[-1].tolist()]}))
    commands = {"mirror": ["mirror", str(walk)],
                "retime": ["retime", str(walk), "--speed", "0.5"],
                "loop": ["loop", str(walk), "--frames", "10:150"],
                "stitch": ["stitch", str(walk), str(walk), "--keep-frames"],
                "path": ["path", str(walk), "--path", str(tmp_path / "arc.json")]}
    jobs = [{"mirror": {"clip": "walk.bvh"}}, {"retime": {"clip": "walk.bvh", "speed": 0.5}},
            {"loop": {"clip": "walk.bvh", "frames": "10:150"}},
            {"stitch": {"clips": ["walk.bvh", "walk.bvh"], "keep_frames": True}},
            {"path": {"clip": "walk.bvh", "path": "arc.json"}}]
    (tmp_path / "jobs.json").write_text(json.dumps({"jobs": jobs}))
    out = tmp_path / "out"
    assert main(["batch", str(tmp_path / "jobs.json"), "--out", str(out), "-q",
                 "--workers", "1"]) == 0
    made = {"mirror": "walk", "retime": "walk.x0.5", "loop": "walk.10-150",
            "stitch": "walk+walk", "path": "walk"}
    for kind, args in commands.items():
        alone = tmp_path / f"{kind}.bvh"
        assert main([*args, "-o", str(alone), "-q"]) == 0
        job = read_bvh(out / kind / f"{made[kind]}.bvh").positions()
        assert job.shape == read_bvh(alone).positions().shape
        assert np.abs(job - read_bvh(alone).positions()).max() < 1e-9, kind
    capsys.readouterr()
    # their fields are checked before any work: the job's line, one line, exit 2
    for job, field in (({"retime": {"clip": "walk.bvh"}}, "retime: expected one of"),
                       ({"retime": {"clip": "walk.bvh", "speed": -1}}, "retime.speed"),
                       ({"stitch": {"clips": ["walk.bvh"]}}, "stitch.clips"),
                       ({"stitch": {"clips": ["walk.bvh", "../x.bvh"]}}, "stitch.clips"),
                       ({"loop": {"clip": "walk.bvh", "frames": 5}}, "loop.frames")):
        (tmp_path / "bad.json").write_text('{"jobs": [\n' + json.dumps(job) + "\n]}")
        assert main(["batch", str(tmp_path / "bad.json"), "--out", str(tmp_path / "o2")]) == 2
        err = capsys.readouterr().err
        assert f"bad.json:2: {field}" in err and err.count("\n") == 1, err
        assert not (tmp_path / "o2").exists()
