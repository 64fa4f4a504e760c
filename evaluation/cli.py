"""The evaluation layer's commands: ``compare`` (one edit) and ``evaluate`` (the paper's results)."""
from __future__ import annotations


def cmd_compare(args) -> int:
    from .experiments import cli_compare

    return int(cli_compare(args) or 0)


def cmd_evaluate(args) -> int:
    from .experiments import cli_evaluate

    return int(cli_evaluate(args) or 0)


def register(sub) -> None:
    """Add ``compare`` and ``evaluate`` to the root parser (entry point ``motionlap.commands``)."""
    q = sub.add_parser("compare", help="our method against the baselines on one edit: "
                                       "table, summary.json, plots")
    q.add_argument("clip")
    q.add_argument("--edits", required=True, help="EDITS.json")
    q.add_argument("-o", "--out", default="out/compare", help="output folder")
    q.add_argument("--up", default="+Y")
    q.set_defaults(func=cmd_compare)

    q = sub.add_parser("evaluate", help="the paper's results on CMU clips: the edits, Table 1, "
                                        "the alpha/beta sweep (one command)")
    q.add_argument("-o", "--out", default="out/evaluation", help="output folder")
    q.add_argument("--mocap", help="folder of the CMU clips (default ../shared/mocap)")
    q.add_argument("--quick", action="store_true", help="smaller sweep")
    q.set_defaults(func=cmd_evaluate)
