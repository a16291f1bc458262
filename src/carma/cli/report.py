"""``carma report FILE.mcap --out DIR``: figures (PNG) and an HTML page from a recording."""

from __future__ import annotations

import json
from pathlib import Path

from carma.core.errors import ConfigError


def register(sub) -> None:
    parser = sub.add_parser(
        "report", help="figures (PNG) and an HTML page from a recording",
        description="Writes a time-space diagram, speed profiles, platoon gaps and spacing errors, "
                    "accelerations and message counts over time, and index.html showing them (with the "
                    "metrics of --json REPORT, e.g. the file 'carma sim run --report' wrote).")
    parser.add_argument("bag", help="an MCAP file or bag directory (e.g. from 'carma sim run --record')")
    parser.add_argument("--out", required=True, metavar="DIR", help="output directory")
    parser.add_argument("--json", metavar="REPORT", help="a session report JSON to show with the figures")
    parser.set_defaults(func=make_report)


def make_report(args) -> int:
    from carma.report.html import write_report_page

    report = None
    if args.json:
        try:
            report = json.loads(Path(args.json).read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise ConfigError(f"--json {args.json}: cannot read a JSON report ({exc})") from None
    page = write_report_page(args.bag, args.out, report=report)
    print(f"report: {page}")
    return 0
