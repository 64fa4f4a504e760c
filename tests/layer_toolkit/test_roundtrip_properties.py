"""Property tests (hypothesis): what is written reads back the same.

BVH: any pose of the bundled walk's skeleton (random Euler angles, root path, frame time)
written by ``bvh_text`` reads back with the same joints, channels and forward kinematics.
EDITS.json: a parsed spec written by ``EditSpec.to_json`` parses back to the same spec.
"""
from __future__ import annotations

import numpy as np

from helpers import require_extra

hypothesis = require_extra("hypothesis", "test")
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from hypothesis.extra.numpy import arrays  # noqa: E402

from motionlap.toolkit.bvh import (bvh_text, motion_from_channels, motion_to_channels,  # noqa: E402
                                   read_bvh)
from motionlap.toolkit.edits import parse_edits  # noqa: E402
from motionlap.toolkit.paths import BUNDLED_CLIP  # noqa: E402

WALK = read_bvh(BUNDLED_CLIP).slice(0, 4)
C = WALK.source_channels.shape[1]
angles = st.floats(-179.0, 179.0, allow_nan=False, width=32)


@settings(max_examples=40, deadline=None)
@given(values=arrays(np.float64, (3, C), elements=angles),
       frame_time=st.floats(1e-3, 1.0, allow_nan=False))
def test_bvh_text_reads_back_the_same_motion(values, frame_time):
    motion = motion_from_channels(WALK.skeleton, values, frame_time)
    again = read_bvh("<memory>", text=bvh_text(motion))
    assert again.skeleton.names == motion.skeleton.names
    assert again.skeleton.channels == motion.skeleton.channels
    assert np.isclose(again.frame_time, frame_time, rtol=1e-5)
    # six decimals in the file: positions agree to a few millionths of the body's size
    assert np.abs(again.positions() - motion.positions()).max() < 1e-3
    assert np.allclose(motion_to_channels(again), np.round(motion_to_channels(motion), 6),
                       atol=2e-6)


joint = st.sampled_from(["RightFoot", "LeftFoot", "Head", "LeftHand", "Hips"])
frame = st.integers(0, WALK.num_frames - 1)
vec = st.lists(st.floats(-50, 50, allow_nan=False), min_size=3, max_size=3)
constraint = st.one_of(
    st.builds(lambda j, f, v: {"joint": j, "frame": f, "offset": v}, joint, frame, vec),
    st.builds(lambda j, f, v: {"joint": j, "frame": f, "position": v}, joint, frame, vec),
    st.builds(lambda j, a: {"joint": j, "frames": [a, a], "fixed": True}, joint, frame),
    st.builds(lambda f, d: {"frame": f, "rotate": {"axis": [0, 1, 0], "degrees": d,
                                                   "pivot": "Hips"}},
              frame, st.floats(-180, 180, allow_nan=False)))


@settings(max_examples=60, deadline=None)
@given(constraints=st.lists(constraint, max_size=6),
       alpha=st.floats(0, 100, allow_nan=False), iterations=st.integers(0, 50))
def test_edits_json_reads_back_the_same_spec(constraints, alpha, iterations):
    doc = {"temporal": {"alpha": alpha}, "iterations": iterations, "constraints": constraints}
    spec = parse_edits(doc, WALK.skeleton, WALK.num_frames)
    written = spec.to_json(WALK.skeleton)
    again = parse_edits(written, WALK.skeleton, WALK.num_frames)
    assert again.to_json(WALK.skeleton) == written
    assert again.settings == spec.settings and again.frames == spec.frames
    assert len(again.constraints) == len(constraints)
