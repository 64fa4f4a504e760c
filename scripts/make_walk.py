"""Generate the bundled default clip ``data/walk.bvh``: a procedural walk.

Run from the repository root::

    python scripts/make_walk.py [--out data/walk.bvh]

It writes the walk of ``procedural_walk`` of ``scripts/walkgen.py`` (defaults:
360 frames at 120 fps, 1.2 m/s, CMU-like skeleton in CMU units, Y up), reads
the file back and prints what it measured: speed, foot heights and foot
skate (how far each foot slides while planted, with the contacts of
:func:`motionlap.toolkit.contacts.detect_contacts`).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent

from motionlap.toolkit.bvh import read_bvh, write_bvh  # noqa: E402
from motionlap.toolkit.contacts import detect_contacts, foot_joints, joint_slides  # noqa: E402
from walkgen import CMU_UNIT_METRES, procedural_walk  # noqa: E402  (scripts/walkgen.py)


def _tidy(x: float) -> float:
    """``x`` rounded to 4 decimals, without a negative zero."""
    return round(float(x), 4) + 0.0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(REPO_ROOT / "data" / "walk.bvh"),
                        help="where to write the clip (default: data/walk.bvh)")
    args = parser.parse_args(argv)

    write_bvh(args.out, procedural_walk())
    motion = read_bvh(args.out)
    positions = motion.positions()
    root = motion.root_positions
    seconds = (motion.num_frames - 1) * motion.frame_time
    speed = float(root[-1, 2] - root[0, 2]) / seconds

    print(f"wrote {args.out}")
    print(f"frames: {motion.num_frames} at {1.0 / motion.frame_time:.0f} fps "
          f"({motion.num_frames * motion.frame_time:.2f} s), {motion.skeleton.num_joints} joints")
    print(f"speed: {speed:.2f} units/s = {speed * CMU_UNIT_METRES:.2f} m/s along +Z")
    print(f"root height: {root[:, 1].min():.2f} .. {root[:, 1].max():.2f} units, "
          f"sideways: {root[:, 0].min():.2f} .. {root[:, 0].max():.2f}")
    print(f"lowest joint over the clip: {_tidy(positions[:, :, 1].min()):.4f} units")
    contacts = detect_contacts(positions, motion.skeleton, motion.frame_time)
    slides = joint_slides(positions, contacts)
    for foot, joints in foot_joints(motion.skeleton).items():
        low = positions[:, joints, 1].min(axis=1)
        cols = contacts.of_side(foot)
        print(f"{foot} foot: height {_tidy(low.min()):.3f} .. {low.max():.3f} units; "
              f"planted {contacts.foot(foot).sum()} of {motion.num_frames} frames, its joints "
              f"sliding {slides[cols].sum():.3f} units in all while planted")
    return 0


if __name__ == "__main__":
    sys.exit(main())
