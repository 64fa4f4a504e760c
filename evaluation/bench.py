"""``motionlap bench --peers``: the libraries people use today, timed on the same work.

Registered as the ``peers`` section of ``motionlap bench`` (entry-point group
``motionlap.bench``): ``bvhio`` reading the same BVH file as the core's
``bvh_load`` measurement (``pip install 'motionlap[bench]'``).
"""
from __future__ import annotations

from pathlib import Path

from motionlap.toolkit.bench import BenchSection, bvh_load_clip, median_time
from motionlap.toolkit.bvh import read_bvh


def bench_peers(quick: bool, clip: Path, log) -> dict:
    """BVH loading: bvhio against motionlap's reader on the file the core bench loads."""
    path = bvh_load_clip(clip)
    repeats = 3 if quick else 7
    read_bvh(path)
    ours = median_time(lambda: read_bvh(path), repeats)
    out = {"bvh_load": {"file": path.name, "motionlap_s": ours}}
    try:
        import bvhio
    except ImportError:
        out["bvh_load"]["bvhio_s"] = None
        out["bvh_load"]["bvhio_note"] = "bvhio not installed (pip install 'motionlap[bench]')"
        return out
    theirs = median_time(lambda: bvhio.readAsBvh(str(path)), max(repeats // 2, 1))
    out["bvh_load"].update(bvhio_s=theirs, bvhio_over_motionlap=theirs / ours)
    return out


SECTION = BenchSection("peers", "also time peer libraries on the same work (bvhio reading the "
                       "BVH; extra [bench])", bench_peers)
