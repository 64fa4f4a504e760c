"""The evaluation layer's commands: ``compare`` (one edit) and ``evaluate`` (the paper's results).

Argument parsing and printing only; the work is :func:`motionlap.evaluation.compare.compare_clip`
and :func:`motionlap.evaluation.evaluate.evaluate`, imported when a command runs (matplotlib
and the solver are not loaded for ``motionlap --help``).
"""
from __future__ import annotations

import os


def cmd_compare(args) -> int:
    """``motionlap compare CLIP --edits EDITS.json [-o DIR] [--up AXIS]``."""
    from motionlap.toolkit.io import check_output_folder, clip_options

    from .compare import PLOTS, compare_clip, format_table

    check_output_folder(args.out, "-o", [args.clip, args.edits],
                        names=[*PLOTS.values(), "details.json", "summary.json"])
    res = compare_clip(args.clip, args.edits, args.out, args.up, **clip_options(args))
    print(format_table(res["summary"], res["details"]["foot_skate_original"]))
    print(f"wrote {os.path.join(args.out, 'summary.json')} and "
          + ", ".join(res["plots"].values()))
    return 0


def cmd_evaluate(args) -> int:
    """``motionlap evaluate [-o DIR] [--mocap DIR] [--quick]``."""
    from motionlap.toolkit.io import check_output_folder

    from .evaluate import evaluate

    check_output_folder(args.out, "-o")  # a folder (made when missing)
    print(evaluate(args.out, args.mocap, args.quick))
    return 0


def register(sub) -> None:
    """Add ``compare`` and ``evaluate`` to the root parser (entry point ``motionlap.commands``)."""
    from motionlap.toolkit.io import add_clip_options

    q = sub.add_parser("compare", help="our method against the baselines on one edit: "
                                       "table, summary.json, plots")
    q.add_argument("clip")
    q.add_argument("--edits", required=True, help="EDITS.json")
    q.add_argument("-o", "--out", default="out/compare", help="output folder")
    q.add_argument("--up", default="+Y")
    add_clip_options(q)
    q.set_defaults(func=cmd_compare)

    q = sub.add_parser("evaluate", help="the paper's results on CMU clips: the edits, Table 1, "
                                        "the alpha/beta sweep (one command)")
    q.add_argument("-o", "--out", default="out/evaluation", help="output folder")
    q.add_argument("--mocap", help="folder of the CMU clips (default ../shared/mocap)")
    q.add_argument("--quick", action="store_true", help="smaller sweep")
    q.set_defaults(func=cmd_evaluate)
