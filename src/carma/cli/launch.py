"""``carma launch FILE``: start the nodes of a launch file, in one process or several.

Runs until the file's ``duration_s`` (or ``--duration``) or until Ctrl-C / SIGTERM, which
stop every process of the launch cleanly; then prints a JSON summary."""

from __future__ import annotations

import argparse
import json


def register(sub) -> None:
    parser = sub.add_parser("launch", help="start a set of nodes from a launch file (YAML)")
    parser.add_argument("file", help="launch file")
    parser.add_argument("--process", help="run only this process group (used for child processes)")
    parser.add_argument("--duration", type=float, help="stop after this many seconds (default: the file's "
                        "duration_s, else run until Ctrl-C)")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)  # started by a parent launch
    parser.set_defaults(func=run)


def run(args) -> int:
    from carma.core.launch import load_launch_file, run_launch

    launch = load_launch_file(args.file)
    summary = run_launch(launch, args.process, duration_s=args.duration, child=args.child)
    print(json.dumps(summary, indent=2, default=str), flush=True)
    failed = summary["failures"] or any(code not in (0, None) for code in summary.get("children", {}).values())
    return 1 if failed else 0
